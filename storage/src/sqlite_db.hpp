// Internal: a thin RAII layer over one sqlite3 connection (prepared
// statement cache, typed binds/columns, error mapping, transactions).
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab::storage::detail {

// Maps a SQLite result code to an Error (see store.hpp for the codes).
Error sqlite_error(sqlite3* db, int rc, std::string_view what);

class Db;

// A cached prepared statement; reset and unbound when the handle goes away.
class Stmt {
 public:
  Stmt(Db* db, sqlite3_stmt* s) : db_(db), s_(s) {}
  ~Stmt();
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt(Stmt&& o) noexcept : db_(o.db_), s_(o.s_) { o.s_ = nullptr; }

  Stmt& bind(int i, std::int64_t v);
  Stmt& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Stmt& bind(int i, bool v) { return bind(i, static_cast<std::int64_t>(v ? 1 : 0)); }
  Stmt& bind(int i, double v);
  Stmt& bind(int i, std::string_view v);
  Stmt& bind(int i, const std::string& v) { return bind(i, std::string_view(v)); }
  Stmt& bind(int i, const char* v) { return bind(i, std::string_view(v)); }
  Stmt& bind(int i, const std::optional<std::int64_t>& v);
  Stmt& bind(int i, const std::optional<std::string>& v);
  Stmt& bind_blob(int i, std::span<const std::uint8_t> v);
  Stmt& bind_null(int i);

  // true: a row is ready; false: done. Errors mapped with `what`.
  Result<bool> step(std::string_view what);
  // Runs to completion (for INSERT/UPDATE/DELETE).
  Status run(std::string_view what);

  std::int64_t i64(int c) const { return sqlite3_column_int64(s_, c); }
  double f64(int c) const { return sqlite3_column_double(s_, c); }
  bool is_null(int c) const { return sqlite3_column_type(s_, c) == SQLITE_NULL; }
  std::string text(int c) const;
  std::optional<std::int64_t> opt_i64(int c) const;
  std::optional<std::string> opt_text(int c) const;
  std::vector<std::uint8_t> blob(int c) const;
  std::int64_t bytes(int c) const { return sqlite3_column_bytes(s_, c); }
  // Shape of the current row (for generic copies: admin.cpp).
  int column_count() const { return sqlite3_column_count(s_); }
  const char* column_name(int c) const { return sqlite3_column_name(s_, c); }
  int column_type(int c) const { return sqlite3_column_type(s_, c); }

 private:
  Db* db_;
  sqlite3_stmt* s_;
};

class Db {
 public:
  Db() = default;
  ~Db();
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;

  // Opens/creates the file and sets the busy timeout (no pragmas yet).
  Status open(const std::string& path, int busy_timeout_ms);
  sqlite3* handle() const { return db_; }

  // Prepares (or reuses) a statement. Errors are programming errors in
  // our SQL or a closed/corrupt file.
  Result<Stmt> prepare(const char* sql);
  // Runs one or more statements without results.
  Status exec(const char* sql, std::string_view what);
  std::int64_t last_insert_id() const { return sqlite3_last_insert_rowid(db_); }
  std::int64_t changes() const { return sqlite3_changes64(db_); }
  bool in_transaction() const { return sqlite3_get_autocommit(db_) == 0; }

  // Runs fn inside a write transaction (BEGIN IMMEDIATE, or a savepoint
  // when already inside one); commits when fn's result is ok.
  template <class F>
  auto write(std::string_view what, F&& fn) -> decltype(fn()) {
    const bool outer = !in_transaction();
    if (Status st = exec(outer ? "BEGIN IMMEDIATE" : "SAVEPOINT w", what); !st.ok())
      return st.error();
    auto r = fn();
    if (r.ok()) {
      if (Status st = exec(outer ? "COMMIT" : "RELEASE w", what); !st.ok()) {
        rollback(outer);
        return st.error();
      }
    } else {
      rollback(outer);
    }
    return r;
  }
  void rollback(bool outer);

  std::recursive_mutex& mutex() { return mutex_; }

 private:
  sqlite3* db_ = nullptr;
  std::map<std::string, sqlite3_stmt*, std::less<>> cache_;
  std::recursive_mutex mutex_;
};

}  // namespace grasplab::storage::detail
