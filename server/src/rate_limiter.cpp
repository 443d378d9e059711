#include "grasplab/server/rate_limiter.hpp"

#include <algorithm>

namespace grasplab::server {

RateLimiter::RateLimiter(const Clock& clock, RateLimit limit, std::size_t max_keys)
    : clock_(clock), limit_(limit), max_keys_(std::max<std::size_t>(1, max_keys)) {
  limit_.max_events = std::max(1, limit_.max_events);
  limit_.window_ms = std::max<std::int64_t>(1, limit_.window_ms);
}

void RateLimiter::prune(std::deque<std::int64_t>& q, std::int64_t now) const {
  while (!q.empty() && q.front() <= now - limit_.window_ms) q.pop_front();
}

std::int64_t RateLimiter::retry_after_s(const std::string& key) {
  std::lock_guard lock(mu_);
  auto it = events_.find(key);
  if (it == events_.end()) return 0;
  const std::int64_t now = clock_.now_ms();
  prune(it->second, now);
  if (static_cast<int>(it->second.size()) < limit_.max_events) {
    if (it->second.empty()) events_.erase(it);
    return 0;
  }
  // the oldest event in the window leaves it at front + window
  const std::int64_t wait_ms = it->second.front() + limit_.window_ms - now;
  return std::max<std::int64_t>(1, (wait_ms + 999) / 1000);
}

void RateLimiter::record(const std::string& key) {
  std::lock_guard lock(mu_);
  record_locked(key);
}

std::int64_t RateLimiter::try_reserve(const std::string& key) {
  std::lock_guard lock(mu_);
  const std::int64_t now = clock_.now_ms();
  if (auto it = events_.find(key); it != events_.end()) {
    prune(it->second, now);
    if (static_cast<int>(it->second.size()) >= limit_.max_events) {
      const std::int64_t wait_ms = it->second.front() + limit_.window_ms - now;
      return std::max<std::int64_t>(1, (wait_ms + 999) / 1000);
    }
  }
  record_locked(key);
  return 0;
}

void RateLimiter::release(const std::string& key) {
  std::lock_guard lock(mu_);
  auto it = events_.find(key);
  if (it == events_.end()) return;
  if (!it->second.empty()) it->second.pop_back();
  if (it->second.empty()) events_.erase(it);
}

void RateLimiter::record_locked(const std::string& key) {
  const std::int64_t now = clock_.now_ms();
  auto it = events_.find(key);
  if (it == events_.end()) {
    if (events_.size() >= max_keys_) {
      // forget the key with the oldest newest event
      auto victim = events_.begin();
      for (auto j = events_.begin(); j != events_.end(); ++j) {
        const std::int64_t a = j->second.empty() ? 0 : j->second.back();
        const std::int64_t b = victim->second.empty() ? 0 : victim->second.back();
        if (a < b) victim = j;
      }
      events_.erase(victim);
    }
    it = events_.emplace(key, std::deque<std::int64_t>{}).first;
  }
  prune(it->second, now);
  it->second.push_back(now);
  // never keep more than needed to decide
  while (static_cast<int>(it->second.size()) > limit_.max_events) it->second.pop_front();
}

void RateLimiter::reset(const std::string& key) {
  std::lock_guard lock(mu_);
  events_.erase(key);
}

std::size_t RateLimiter::tracked_keys() const {
  std::lock_guard lock(mu_);
  return events_.size();
}

}  // namespace grasplab::server
