// grasplab admin's database tasks: status, migrate, copy SQLite -> PostgreSQL.
#include "grasplab/storage/admin.hpp"

#include <filesystem>
#include <map>
#include <string>

#include "grasplab/storage/pg_store.hpp"
#include "grasplab/storage/sqlite_store.hpp"
#include "migrations.hpp"
#include "pg_migrations.hpp"
#include "sqlite_repos.hpp"

namespace grasplab::storage {
namespace {

constexpr std::string_view kSqlitePrefix = "sqlite:";

std::string sqlite_path(const std::string& location) {
  if (location.rfind(kSqlitePrefix, 0) == 0) return location.substr(kSqlitePrefix.size());
  return location;
}

// Tables with an identity id (the rest are keyed by a token or a parent).
bool has_id(const std::string& t) {
  return t != "auth_sessions" && t != "password_resets" && t != "condition_assignments" &&
         t != "study_participants" && t != "demonstration_ground_truth" &&
         t != "library_object_files" && t != "library_object_previews" &&
         t != "object_set_members" && t != "environment_leases";
}

Result<std::vector<TableCount>> sqlite_counts(detail::Db& db) {
  std::vector<TableCount> out;
  for (const std::string& t : lab_tables()) {
    GL_PREPARE(e, db, "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = ?");
    e.bind(1, t);
    Result<bool> row = e.step("find table");
    if (!row.ok()) return row.error();
    if (e.i64(0) == 0) continue;
    const std::string q = "SELECT count(*) FROM " + t;
    GL_PREPARE(c, db, q.c_str());
    row = c.step("count rows");
    if (!row.ok()) return row.error();
    out.push_back({t, c.i64(0)});
  }
  return out;
}

Result<std::vector<TableCount>> pg_counts(detail::pg::Db& db) {
  std::vector<TableCount> out;
  for (const std::string& t : lab_tables()) {
    PG_PREPARE(e, db, "SELECT to_regclass(?) IS NOT NULL");
    e.bind(1, t);
    Result<bool> row = e.step("find table");
    if (!row.ok()) return row.error();
    if (e.text(0) != "t") continue;
    const std::string q = "SELECT count(*) FROM " + t;
    PG_PREPARE(c, db, q.c_str());
    row = c.step("count rows");
    if (!row.ok()) return row.error();
    out.push_back({t, c.i64(0)});
  }
  return out;
}

// Copies one table's rows (every column, by name) from the SQLite
// snapshot into the PostgreSQL transaction; returns the row count.
Result<std::int64_t> copy_table(detail::Db& src, detail::pg::Db& dst, const std::string& table) {
  const std::string q = "SELECT * FROM " + table + (has_id(table) ? " ORDER BY id" : "");
  GL_PREPARE(s, src, q.c_str());
  Result<bool> row = s.step("read " + table);
  if (!row.ok()) return row.error();
  if (!*row) return 0;
  const int ncols = s.column_count();
  std::string ins = "INSERT INTO " + table + "(";
  std::string vals;
  for (int c = 0; c < ncols; ++c) {
    if (c) {
      ins += ", ";
      vals += ", ";
    }
    ins += s.column_name(c);
    vals += "?";
  }
  ins += ") VALUES(" + vals + ")";
  std::int64_t n = 0;
  while (*row) {
    PG_PREPARE(p, dst, ins.c_str());
    for (int c = 0; c < ncols; ++c) {
      switch (s.column_type(c)) {
        case SQLITE_NULL:
          p.bind_null(c + 1);
          break;
        case SQLITE_INTEGER:
          p.bind(c + 1, s.i64(c));
          break;
        case SQLITE_FLOAT:
          p.bind(c + 1, s.f64(c));
          break;
        case SQLITE_BLOB: {
          const std::vector<std::uint8_t> b = s.blob(c);
          p.bind_blob(c + 1, b);
          break;
        }
        default:
          p.bind(c + 1, s.text(c));
          break;
      }
    }
    GL_TRY(p.run("copy a row of " + table));
    ++n;
    row = s.step("read " + table);
    if (!row.ok()) return row.error();
  }
  return n;
}

}  // namespace

const std::vector<std::string>& lab_tables() {
  static const std::vector<std::string> kTables = {
      "users",
      "auth_sessions",
      "password_resets",
      "studies",
      "conditions",
      "condition_assignments",
      "environments",
      "environment_leases",
      "slots",
      "appointments",
      "participant_links",
      "study_participants",
      "queue_entries",
      "participant_sessions",
      "events",
      "demonstrations",
      "demonstration_ground_truth",
      "learning_runs",
      "object_models",
      "model_grasps",
      "merge_pairs",
      "library_objects",
      "library_object_files",
      "library_object_previews",
      "object_sets",
      "object_set_members",
  };
  return kTables;
}

Result<StoreStatus> store_status(const std::string& location) {
  StoreStatus st;
  if (is_pg_location(location)) {
    st.backend = "postgresql";
    st.known_version = detail::pg::known_schema_version();
    auto conn = detail::pg::open_connection(location);
    if (!conn.ok()) return conn.error();
    detail::pg::Db db(std::move(*conn));
    Result<int> v = detail::pg::current_version(db);
    if (!v.ok()) return v.error();
    st.schema_version = *v;
    auto counts = pg_counts(db);
    if (!counts.ok()) return counts.error();
    st.counts = std::move(*counts);
    return st;
  }
  st.backend = "sqlite";
  st.known_version = detail::known_schema_version();
  const std::string path = sqlite_path(location);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    return make_error("not_found", "no database file at " + path, "db");
  detail::Db db;
  GL_TRY(db.open(path, 5000));
  Result<int> v = detail::current_version(db);
  if (!v.ok()) return v.error();
  st.schema_version = *v;
  auto counts = sqlite_counts(db);
  if (!counts.ok()) return counts.error();
  st.counts = std::move(*counts);
  return st;
}

Result<int> migrate_store(const std::string& location) {
  auto s = open_store(location);
  if (!s.ok()) return s.error();
  return (*s)->schema_version();
}

Result<std::vector<TableCount>> copy_store(
    const std::string& from, const std::string& to,
    const std::function<void(const std::string&, std::int64_t)>& progress) {
  if (is_pg_location(from) || !is_pg_location(to))
    return make_error("not_supported",
                      "copy goes from a SQLite file (sqlite:PATH) to a PostgreSQL database "
                      "(postgresql://...)",
                      "from");
  const std::string path = sqlite_path(from);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    return make_error("not_found", "no database file at " + path, "from");
  detail::Db src;
  GL_TRY(src.open(path, 5000));
  Result<int> src_version = detail::current_version(src);
  if (!src_version.ok()) return src_version.error();
  if (*src_version != detail::known_schema_version())
    return make_error("conflict",
                      "the source is at schema version " + std::to_string(*src_version) + ", not " +
                          std::to_string(detail::known_schema_version()) +
                          "; run grasplab admin migrate --db " + from + " first",
                      "from");
  // The target gets the current schema (migrating it if new), then one
  // transaction takes every row.
  {
    auto target = open_pg_store(to);
    if (!target.ok()) return target.error();
  }
  auto conn = detail::pg::open_connection(to);
  if (!conn.ok()) return conn.error();
  detail::pg::Db dst(std::move(*conn));

  GL_TRY(src.exec("BEGIN", "start the source snapshot"));
  std::vector<TableCount> copied;
  Status st = dst.write("copy the lab", [&]() -> Status {
    auto before = pg_counts(dst);
    if (!before.ok()) return before.error();
    for (const TableCount& c : *before)
      if (c.rows > 0)
        return make_error("conflict",
                          "the target database is not empty (" + c.table + " has " +
                              std::to_string(c.rows) + " rows); copy only into a new database",
                          "to");
    for (const std::string& t : lab_tables()) {
      Result<std::int64_t> n = copy_table(src, dst, t);
      if (!n.ok()) return n.error();
      copied.push_back({t, *n});
      if (has_id(t) && *n > 0) {
        // Identity columns continue after the copied ids.
        const std::string q = "SELECT setval(pg_get_serial_sequence('" + t +
                              "', 'id'), (SELECT max(id) FROM " + t + "))";
        GL_TRY(dst.exec(q.c_str(), "advance the ids of " + t));
      }
      if (progress) progress(t, *n);
    }
    // Verify inside the transaction: a mismatch commits nothing.
    auto src_counts = sqlite_counts(src);
    if (!src_counts.ok()) return src_counts.error();
    auto dst_counts = pg_counts(dst);
    if (!dst_counts.ok()) return dst_counts.error();
    std::map<std::string, std::int64_t> want, got;
    for (const auto& c : *src_counts) want[c.table] = c.rows;
    for (const auto& c : *dst_counts) got[c.table] = c.rows;
    for (const auto& [t, n] : want)
      if (got[t] != n)
        return make_error("storage_error", "copy verification failed: " + t + " has " +
                                               std::to_string(got[t]) + " rows in the target, " +
                                               std::to_string(n) + " in the source");
    return ok_status();
  });
  src.rollback(true);
  if (!st.ok()) return st.error();
  return copied;
}

}  // namespace grasplab::storage
