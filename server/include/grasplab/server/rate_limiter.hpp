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
  // Forgets the key (e.g. after a successful login).
  void reset(const std::string& key);
  std::size_t tracked_keys() const;

 private:
  void prune(std::deque<std::int64_t>& q, std::int64_t now) const;

  const Clock& clock_;
  RateLimit limit_;
  std::size_t max_keys_;
  mutable std::mutex mu_;
  std::unordered_map<std::string, std::deque<std::int64_t>> events_;
};

}  // namespace grasplab::server
