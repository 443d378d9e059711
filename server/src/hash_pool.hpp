// HashPool: the threads that run password hashing (argon2id: tens of
// milliseconds and 64 MiB each at the interactive cost), apart from the
// HTTP handler pool. A handler hands its hash to the pool and waits; the
// pool runs at most `threads` at once and lets at most `queue_capacity`
// more wait. Beyond that run() refuses at once with "busy" (503), so at
// most threads + queue_capacity handler threads ever wait for hashing and
// the rest keep serving everyone else (/healthz, the API, the live lab).
// Keep the handler pool larger than that sum (App::hashing_handler_threads).
// Thread-safe.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab::server {

class HashPool {
 public:
  // threads 1..16, queue_capacity 0..256 (clamped). `before_job` (may be
  // null) runs on the pool thread before every job (tests hold the pool
  // with it).
  HashPool(int threads, std::size_t queue_capacity, std::function<void()> before_job = nullptr);
  ~HashPool();  // finishes queued jobs, joins
  HashPool(const HashPool&) = delete;
  HashPool& operator=(const HashPool&) = delete;

  // Runs `job` on a pool thread and returns when it is done. Error "busy"
  // (nothing run) when every thread is busy and the queue is full;
  // "stopped" during shutdown.
  Status run(std::function<void()> job);

  struct Stats {
    int running = 0;
    std::size_t queued = 0;
    std::uint64_t refused = 0;  // run() calls answered busy
  };
  Stats stats() const;

 private:
  struct Job;
  void work();

  const int threads_;
  const std::size_t capacity_;
  std::function<void()> before_job_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job*> queue_;
  int running_ = 0;
  std::uint64_t refused_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> pool_;
};

}  // namespace grasplab::server
