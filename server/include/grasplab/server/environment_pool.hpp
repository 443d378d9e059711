// EnvironmentPool: the in-memory registry of simulated environments this
// process runs, keyed by environment id (storage's Environment.id), and who
// holds each one. Thread-safe. The live part (the Bullet world on its worker
// thread) attaches here in issue 4; this registry only decides who may use
// which environment.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <vector>

namespace grasplab::server {

struct EnvironmentSlot {
  std::int64_t environment_id = 0;
  std::optional<std::int64_t> holder_session_id;  // participant session using it
  std::optional<std::int64_t> reserved_for_user;  // handed to a queue entry, not yet entered
  std::int64_t reserved_at_ms = 0;
};

class EnvironmentPool {
 public:
  // Adds an environment (no-op when known).
  void add(std::int64_t environment_id);
  bool contains(std::int64_t environment_id) const;
  std::size_t size() const;
  std::size_t free_count() const;
  // Free = not held and not reserved. Lowest id first.
  std::optional<std::int64_t> first_free() const;
  // Marks a free (or reserved-for-this-user) environment as held by the
  // session. False when it is unknown or taken by someone else.
  bool acquire(std::int64_t environment_id, std::int64_t session_id,
               std::optional<std::int64_t> user_id = std::nullopt);
  // Reserves a free environment for a user (queue hand-off). False if taken.
  bool reserve(std::int64_t environment_id, std::int64_t user_id, std::int64_t now_ms = 0);
  // The environment reserved for the user, if any.
  std::optional<std::int64_t> reserved_for(std::int64_t user_id) const;
  // Frees reservations older than max_age_ms (the user never entered).
  // Returns how many were freed.
  std::size_t expire_reservations(std::int64_t now_ms, std::int64_t max_age_ms);
  // Frees whatever the session or reservation held.
  void release(std::int64_t environment_id);
  // The environment held by a session, if any.
  std::optional<std::int64_t> held_by(std::int64_t session_id) const;
  std::vector<EnvironmentSlot> snapshot() const;

 private:
  mutable std::mutex mu_;
  std::map<std::int64_t, EnvironmentSlot> envs_;
};

}  // namespace grasplab::server
