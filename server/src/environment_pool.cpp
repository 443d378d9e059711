#include "grasplab/server/environment_pool.hpp"

namespace grasplab::server {

void EnvironmentPool::add(std::int64_t id) {
  std::lock_guard lock(mu_);
  envs_.try_emplace(id, EnvironmentSlot{id, std::nullopt, std::nullopt});
}

bool EnvironmentPool::contains(std::int64_t id) const {
  std::lock_guard lock(mu_);
  return envs_.count(id) != 0;
}

std::size_t EnvironmentPool::size() const {
  std::lock_guard lock(mu_);
  return envs_.size();
}

std::size_t EnvironmentPool::free_count() const {
  std::lock_guard lock(mu_);
  std::size_t n = 0;
  for (const auto& [id, e] : envs_)
    if (!e.holder_session_id && !e.reserved_for_user) ++n;
  return n;
}

std::optional<std::int64_t> EnvironmentPool::first_free() const {
  std::lock_guard lock(mu_);
  for (const auto& [id, e] : envs_)
    if (!e.holder_session_id && !e.reserved_for_user) return id;
  return std::nullopt;
}

bool EnvironmentPool::acquire(std::int64_t id, std::int64_t session_id,
                              std::optional<std::int64_t> user_id) {
  std::lock_guard lock(mu_);
  auto it = envs_.find(id);
  if (it == envs_.end() || it->second.holder_session_id) return false;
  if (it->second.reserved_for_user && (!user_id || *it->second.reserved_for_user != *user_id))
    return false;
  it->second.holder_session_id = session_id;
  it->second.reserved_for_user.reset();
  return true;
}

bool EnvironmentPool::reserve(std::int64_t id, std::int64_t user_id, std::int64_t now_ms) {
  std::lock_guard lock(mu_);
  auto it = envs_.find(id);
  if (it == envs_.end() || it->second.holder_session_id || it->second.reserved_for_user)
    return false;
  it->second.reserved_for_user = user_id;
  it->second.reserved_at_ms = now_ms;
  return true;
}

std::optional<std::int64_t> EnvironmentPool::reserved_for(std::int64_t user_id) const {
  std::lock_guard lock(mu_);
  for (const auto& [id, e] : envs_)
    if (e.reserved_for_user && *e.reserved_for_user == user_id) return id;
  return std::nullopt;
}

std::size_t EnvironmentPool::expire_reservations(std::int64_t now_ms, std::int64_t max_age_ms) {
  std::lock_guard lock(mu_);
  std::size_t n = 0;
  for (auto& [id, e] : envs_) {
    if (e.reserved_for_user && !e.holder_session_id && now_ms - e.reserved_at_ms > max_age_ms) {
      e.reserved_for_user.reset();
      ++n;
    }
  }
  return n;
}

void EnvironmentPool::release(std::int64_t id) {
  std::lock_guard lock(mu_);
  auto it = envs_.find(id);
  if (it == envs_.end()) return;
  it->second.holder_session_id.reset();
  it->second.reserved_for_user.reset();
}

std::optional<std::int64_t> EnvironmentPool::held_by(std::int64_t session_id) const {
  std::lock_guard lock(mu_);
  for (const auto& [id, e] : envs_)
    if (e.holder_session_id && *e.holder_session_id == session_id) return id;
  return std::nullopt;
}

std::vector<EnvironmentSlot> EnvironmentPool::snapshot() const {
  std::lock_guard lock(mu_);
  std::vector<EnvironmentSlot> out;
  for (const auto& [id, e] : envs_) out.push_back(e);
  return out;
}

}  // namespace grasplab::server
