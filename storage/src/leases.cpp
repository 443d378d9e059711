// Leases of environments to lab nodes (store.hpp LeaseRepository), written
// once for both backends: the SQLite and PostgreSQL layers have the same
// Db/Stmt shape, and the claim is one portable upsert (SQLite 3.35+).
#include <string>
#include <vector>

#include "pg_repos.hpp"
#include "sqlite_repos.hpp"
#include "validate.hpp"

namespace grasplab::storage::detail {
namespace {

#ifndef GL_TRY
#define GL_TRY(expr)                                      \
  do {                                                    \
    if (auto _st = (expr); !_st.ok()) return _st.error(); \
  } while (0)
#endif
#define GL_LEASE_PREPARE(var, db, sql)                     \
  auto var##_prepared = (db).prepare(sql);                 \
  if (!var##_prepared.ok()) return var##_prepared.error(); \
  auto& var = *var##_prepared

constexpr const char* kLeaseCols =
    "environment_id, node, node_url, instance, epoch, acquired_at_ms, expires_at_ms";

Status invalid(std::string field, std::string message) {
  return make_error("invalid_argument", std::move(message), std::move(field));
}

Status check_node(const std::string& node) {
  if (node.empty() || node.size() > kMaxNodeName)
    return invalid("node", "a node name has 1.." + std::to_string(kMaxNodeName) + " characters");
  for (std::size_t i = 0; i < node.size(); ++i) {
    const char c = node[i];
    const bool ok = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || (c == '-' && i > 0);
    if (!ok)
      return invalid("node",
                     "a node name is lower-case letters, digits and '-' (not first): '" + node + "'");
  }
  return ok_status();
}

Status check_ttl(std::int64_t now_ms, std::int64_t ttl_ms) {
  if (now_ms < 0) return invalid("now_ms", "time must not be negative");
  if (ttl_ms < kMinLeaseTtlMs || ttl_ms > kMaxLeaseTtlMs)
    return invalid("ttl_ms", "a lease lasts " + std::to_string(kMinLeaseTtlMs) + ".." +
                                 std::to_string(kMaxLeaseTtlMs) + " ms");
  return ok_status();
}

template <class Stmt>
EnvironmentLease read_lease(const Stmt& s) {
  EnvironmentLease l;
  l.environment_id = s.i64(0);
  l.node = s.text(1);
  l.node_url = s.text(2);
  l.instance = s.text(3);
  l.epoch = s.i64(4);
  l.acquired_at_ms = s.i64(5);
  l.expires_at_ms = s.i64(6);
  return l;
}

template <class Db>
class LeaseRepositoryImpl final : public LeaseRepository {
 public:
  explicit LeaseRepositoryImpl(Db& db) : db_(db) {}

  Result<EnvironmentLease> claim(std::int64_t environment_id, const std::string& node,
                                 const std::string& node_url, const std::string& instance,
                                 std::int64_t now_ms, std::int64_t ttl_ms) override {
    GL_TRY(check_id("environment_id", environment_id));
    GL_TRY(check_node(node));
    GL_TRY(check_text("node_url", node_url, 1, kMaxNodeUrl));
    GL_TRY(check_token("instance", instance, kMaxInstance));
    GL_TRY(check_ttl(now_ms, ttl_ms));
    std::lock_guard<std::recursive_mutex> lock(db_.mutex());
    return db_.write("claim environment lease", [&]() -> Result<EnvironmentLease> {
      GL_LEASE_PREPARE(e, db_, "SELECT 1 FROM environments WHERE id = ?");
      e.bind(1, environment_id);
      Result<bool> exists = e.step("find environment");
      if (!exists.ok()) return exists.error();
      if (!*exists)
        return make_error("not_found",
                          "environment " + std::to_string(environment_id) + " does not exist",
                          "environment_id");
      // free, expired, or this instance's own: one statement, so concurrent
      // claimers of an expired lease serialise on its row and one wins
      GL_LEASE_PREPARE(
          s, db_,
          "INSERT INTO environment_leases(environment_id, node, node_url, instance, epoch, "
          "acquired_at_ms, expires_at_ms) VALUES(?, ?, ?, ?, 1, ?, ?) "
          "ON CONFLICT(environment_id) DO UPDATE SET node = excluded.node, "
          "node_url = excluded.node_url, instance = excluded.instance, "
          "epoch = environment_leases.epoch + "
          "CASE WHEN environment_leases.instance = excluded.instance THEN 0 ELSE 1 END, "
          "acquired_at_ms = CASE WHEN environment_leases.instance = excluded.instance "
          "THEN environment_leases.acquired_at_ms ELSE excluded.acquired_at_ms END, "
          "expires_at_ms = excluded.expires_at_ms "
          "WHERE environment_leases.expires_at_ms <= ? OR "
          "environment_leases.instance = excluded.instance "
          "RETURNING environment_id, node, node_url, instance, epoch, acquired_at_ms, "
          "expires_at_ms");
      s.bind(1, environment_id).bind(2, node).bind(3, node_url).bind(4, instance);
      s.bind(5, now_ms).bind(6, now_ms + ttl_ms).bind(7, now_ms);
      Result<bool> row = s.step("claim environment lease");
      if (!row.ok()) return row.error();
      if (*row) return read_lease(s);
      Result<std::vector<EnvironmentLease>> held = list_locked(environment_id);
      if (!held.ok()) return held.error();
      std::string who = "another node";
      if (!held->empty())
        who = "node '" + held->front().node + "' until " +
              std::to_string(held->front().expires_at_ms) + " ms";
      return make_error("conflict",
                        "environment " + std::to_string(environment_id) + " is held by " + who,
                        "environment_id");
    });
  }

  Result<bool> renew(std::int64_t environment_id, const std::string& instance, std::int64_t epoch,
                     std::int64_t now_ms, std::int64_t ttl_ms) override {
    GL_TRY(check_id("environment_id", environment_id));
    GL_TRY(check_token("instance", instance, kMaxInstance));
    GL_TRY(check_ttl(now_ms, ttl_ms));
    std::lock_guard<std::recursive_mutex> lock(db_.mutex());
    return db_.write("renew environment lease", [&]() -> Result<bool> {
      GL_LEASE_PREPARE(s, db_,
                       "UPDATE environment_leases SET expires_at_ms = ? "
                       "WHERE environment_id = ? AND instance = ? AND epoch = ?");
      s.bind(1, now_ms + ttl_ms).bind(2, environment_id).bind(3, instance).bind(4, epoch);
      GL_TRY(s.run("renew environment lease"));
      return db_.changes() == 1;
    });
  }

  Status release(std::int64_t environment_id, const std::string& instance) override {
    GL_TRY(check_id("environment_id", environment_id));
    GL_TRY(check_token("instance", instance, kMaxInstance));
    std::lock_guard<std::recursive_mutex> lock(db_.mutex());
    return db_.write("release environment lease", [&]() -> Status {
      GL_LEASE_PREPARE(
          s, db_, "DELETE FROM environment_leases WHERE environment_id = ? AND instance = ?");
      s.bind(1, environment_id).bind(2, instance);
      return s.run("release environment lease");
    });
  }

  Result<std::vector<EnvironmentLease>> list() override {
    std::lock_guard<std::recursive_mutex> lock(db_.mutex());
    return list_locked(0);
  }

 private:
  // Every lease, or the one of environment_id (> 0).
  Result<std::vector<EnvironmentLease>> list_locked(std::int64_t environment_id) {
    const std::string sql = std::string("SELECT ") + kLeaseCols + " FROM environment_leases" +
                            (environment_id > 0 ? " WHERE environment_id = ?" : "") +
                            " ORDER BY environment_id";
    GL_LEASE_PREPARE(s, db_, sql.c_str());
    if (environment_id > 0) s.bind(1, environment_id);
    std::vector<EnvironmentLease> out;
    for (;;) {
      Result<bool> row = s.step("list environment leases");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.push_back(read_lease(s));
    }
    return out;
  }

  Db& db_;
};

}  // namespace

std::unique_ptr<LeaseRepository> make_lease_repository(Db& db) {
  return std::make_unique<LeaseRepositoryImpl<Db>>(db);
}

namespace pg {
std::unique_ptr<LeaseRepository> make_lease_repository(Db& db) {
  return std::make_unique<LeaseRepositoryImpl<Db>>(db);
}
}  // namespace pg

}  // namespace grasplab::storage::detail
