#include "hash_pool.hpp"

#include <algorithm>
#include <string>

#include "grasplab/core/thread_name.hpp"

namespace grasplab::server {

struct HashPool::Job {
  std::function<void()> fn;
  bool done = false;
  std::condition_variable done_cv;
};

HashPool::HashPool(int threads, std::size_t queue_capacity, std::function<void()> before_job)
    : threads_(std::clamp(threads, 1, 16)),
      capacity_(std::min<std::size_t>(queue_capacity, 256)),
      before_job_(std::move(before_job)) {
  for (int i = 0; i < threads_; ++i)
    pool_.emplace_back([this, i] {
      set_thread_name("hash-" + std::to_string(i));
      work();
    });
}

HashPool::~HashPool() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (std::thread& t : pool_) t.join();
}

Status HashPool::run(std::function<void()> job) {
  Job j;
  j.fn = std::move(job);
  std::unique_lock lock(mu_);
  if (stopping_) return make_error("stopped", "the server is shutting down", "");
  // a free thread takes the job at once; else it waits in the bounded queue
  if (static_cast<std::size_t>(running_) + queue_.size() >=
      static_cast<std::size_t>(threads_) + capacity_) {
    ++refused_;
    return make_error("busy", "the server is busy hashing passwords; retry in a few seconds", "");
  }
  queue_.push_back(&j);
  cv_.notify_one();
  j.done_cv.wait(lock, [&] { return j.done; });
  return ok_status();
}

void HashPool::work() {
  std::unique_lock lock(mu_);
  for (;;) {
    cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
    if (queue_.empty()) return;  // stopping, nothing left
    Job* j = queue_.front();
    queue_.pop_front();
    ++running_;
    lock.unlock();
    try {
      if (before_job_) before_job_();
      j->fn();
    } catch (...) {
      // a hashing job reports its errors in its own result; never let one
      // kill the pool
    }
    lock.lock();
    --running_;
    j->done = true;
    j->done_cv.notify_all();
  }
}

HashPool::Stats HashPool::stats() const {
  std::lock_guard lock(mu_);
  return Stats{running_, queue_.size(), refused_};
}

}  // namespace grasplab::server
