#include "sqlite_db.hpp"

#include <string>

namespace grasplab::storage::detail {

Error sqlite_error(sqlite3* db, int rc, std::string_view what) {
  const int primary = rc & 0xff;
  std::string detail = db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  std::string msg = std::string(what) + ": " + detail;
  switch (primary) {
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return make_error(
          "busy", std::string(what) + ": the database stayed locked for the whole busy timeout");
    case SQLITE_FULL:
      return make_error("io_error",
                        std::string(what) + ": the database or disk is full; nothing was written");
    case SQLITE_IOERR:
    case SQLITE_CANTOPEN:
    case SQLITE_READONLY:
    case SQLITE_PERM:
    case SQLITE_NOLFS:
      return make_error("io_error", msg);
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return make_error("corrupt", msg);
    case SQLITE_TOOBIG:
      return make_error("invalid_argument", msg);
    case SQLITE_CONSTRAINT:
      switch (rc) {
        case SQLITE_CONSTRAINT_UNIQUE:
        case SQLITE_CONSTRAINT_PRIMARYKEY:
          return make_error("conflict", msg);
        case SQLITE_CONSTRAINT_FOREIGNKEY:
          return make_error("not_found", std::string(what) + ": a referenced row does not exist");
        default:
          return make_error("invalid_argument", msg);
      }
    default:
      return make_error("storage_error", msg);
  }
}

Stmt::~Stmt() {
  if (s_) {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
}

Stmt& Stmt::bind(int i, std::int64_t v) {
  sqlite3_bind_int64(s_, i, v);
  return *this;
}
Stmt& Stmt::bind(int i, double v) {
  sqlite3_bind_double(s_, i, v);
  return *this;
}
Stmt& Stmt::bind(int i, std::string_view v) {
  sqlite3_bind_text64(s_, i, v.data(), v.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
  return *this;
}
Stmt& Stmt::bind(int i, const std::optional<std::int64_t>& v) {
  return v ? bind(i, *v) : bind_null(i);
}
Stmt& Stmt::bind(int i, const std::optional<std::string>& v) {
  return v ? bind(i, std::string_view(*v)) : bind_null(i);
}
Stmt& Stmt::bind_blob(int i, std::span<const std::uint8_t> v) {
  // A zero-length blob is stored as an empty blob, not NULL.
  static const std::uint8_t kEmpty = 0;
  sqlite3_bind_blob64(s_, i, v.empty() ? &kEmpty : v.data(), v.size(), SQLITE_TRANSIENT);
  return *this;
}
Stmt& Stmt::bind_null(int i) {
  sqlite3_bind_null(s_, i);
  return *this;
}

Result<bool> Stmt::step(std::string_view what) {
  const int rc = sqlite3_step(s_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  return sqlite_error(db_->handle(),
                      rc == SQLITE_ERROR ? sqlite3_extended_errcode(db_->handle()) : rc, what);
}

Status Stmt::run(std::string_view what) {
  for (;;) {
    Result<bool> r = step(what);
    if (!r.ok()) return r.error();
    if (!*r) return ok_status();
  }
}

std::string Stmt::text(int c) const {
  const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s_, c));
  if (!p) return {};
  return std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(s_, c)));
}
std::optional<std::int64_t> Stmt::opt_i64(int c) const {
  if (is_null(c)) return std::nullopt;
  return i64(c);
}
std::optional<std::string> Stmt::opt_text(int c) const {
  if (is_null(c)) return std::nullopt;
  return text(c);
}
std::vector<std::uint8_t> Stmt::blob(int c) const {
  const auto* p = static_cast<const std::uint8_t*>(sqlite3_column_blob(s_, c));
  const int n = sqlite3_column_bytes(s_, c);
  if (!p || n <= 0) return {};
  return std::vector<std::uint8_t>(p, p + n);
}

Db::~Db() {
  for (auto& [sql, s] : cache_) sqlite3_finalize(s);
  if (db_) sqlite3_close_v2(db_);
}

Status Db::open(const std::string& path, int busy_timeout_ms) {
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX;
  const int rc = sqlite3_open_v2(path.c_str(), &db_, flags, nullptr);
  if (rc != SQLITE_OK) {
    Error e = sqlite_error(db_, rc, "open database " + path);
    if (e.code == "storage_error") e.code = "io_error";
    return e;
  }
  sqlite3_extended_result_codes(db_, 1);
  sqlite3_busy_timeout(db_, busy_timeout_ms);
  return ok_status();
}

Result<Stmt> Db::prepare(const char* sql) {
  auto it = cache_.find(std::string_view(sql));
  if (it != cache_.end()) return Stmt(this, it->second);
  sqlite3_stmt* s = nullptr;
  const int rc = sqlite3_prepare_v3(db_, sql, -1, SQLITE_PREPARE_PERSISTENT, &s, nullptr);
  if (rc != SQLITE_OK) return sqlite_error(db_, rc, "prepare statement");
  cache_.emplace(std::string(sql), s);
  return Stmt(this, s);
}

Status Db::exec(const char* sql, std::string_view what) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &err);
  if (err) sqlite3_free(err);
  if (rc != SQLITE_OK) return sqlite_error(db_, sqlite3_extended_errcode(db_), what);
  return ok_status();
}

void Db::rollback(bool outer) {
  if (outer) {
    if (in_transaction()) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  } else {
    sqlite3_exec(db_, "ROLLBACK TO w; RELEASE w", nullptr, nullptr, nullptr);
  }
}

}  // namespace grasplab::storage::detail
