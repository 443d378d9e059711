// RateLimiter: counts events per key (an account name, an IP address) in a
// sliding window and says when a key is over its limit. Thread-safe. Memory
// is bounded: at most `max_keys` keys are tracked; when full, the key whose
// newest event is oldest is forgotten first.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <unordered_map>

#include "grasplab/core/clock.hpp"

namespace grasplab::server {

struct RateLimit {
  int max_events = 5;                // allowed events per window, >= 1
  std::int64_t window_ms = 900'000;  // window length, > 0
};

class RateLimiter {
 public:
  RateLimiter(const Clock& clock, RateLimit limit, std::size_t max_keys = 100'000);

  // Seconds until the key may act again (>= 1) when it already has
  // max_events events in the window; 0 when it may act now.
  std::int64_t retry_after_s(const std::string& key);
  // Records one event for the key.
  void record(const std::string& key);
  // Atomically: when the key is under its limit, records one event and
  // returns 0; else records nothing and returns retry_after_s(). Parallel
  // callers can never pass the limit together (check and record are one
  // step), so reserve before the expensive work and release() the
  // reservation when it turned out not to count.
  std::int64_t try_reserve(const std::string& key);
  // Takes back the key's newest event (a reservation that did not count).
  void release(const std::string& key);
  // Forgets the key (e.g. after a successful login).
  void reset(const std::string& key);
  std::size_t tracked_keys() const;

 private:
  void prune(std::deque<std::int64_t>& q, std::int64_t now) const;
  void record_locked(const std::string& key);  // mu_ held

  const Clock& clock_;
  RateLimit limit_;
  std::size_t max_keys_;
  mutable std::mutex mu_;
  std::unordered_map<std::string, std::deque<std::int64_t>> events_;
};

}  // namespace grasplab::server
