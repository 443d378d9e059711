// Internal: a thin RAII layer over one libpq connection with the same shape
// as the SQLite layer (sqlite_db.hpp): cached prepared statements, typed
// binds and columns, SQLSTATE -> Error mapping, transactions with
// savepoints. The PostgreSQL repositories (pg_*.cpp) are written against it.
//
// SQL is written with `?` placeholders (as for SQLite); prepare() numbers
// them $1..$n. Parameters go as text (bytea as binary), results come back
// as text and are parsed on access.
#pragma once

#include <libpq-fe.h>

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab::storage::detail::pg {

// Maps a failed result (or a connection failure when res is null) to an
// Error (codes as in store.hpp).
Error pg_error(PGconn* conn, const PGresult* res, std::string_view what);

// Owns a PGresult.
struct ResultDeleter {
  void operator()(PGresult* r) const { PQclear(r); }
};
using PgResult = std::unique_ptr<PGresult, ResultDeleter>;

// One open connection and its prepared statements (name per SQL text).
// Connections are pooled per location (pg_store.cpp) with their statements.
struct Conn {
  PGconn* conn = nullptr;
  std::map<std::string, std::string, std::less<>> prepared;  // sql -> statement name
  ~Conn() {
    if (conn) PQfinish(conn);
  }
};

class Db;

// A prepared statement with its own parameters and result. Runs at the
// first step()/run(); the whole result is then held in memory.
class Stmt {
 public:
  Stmt(Db* db, std::string name) : db_(db), name_(std::move(name)) {}
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt(Stmt&&) noexcept = default;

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

  // true: a row is ready; false: done.
  Result<bool> step(std::string_view what);
  Status run(std::string_view what);

  std::int64_t i64(int c) const;
  double f64(int c) const;
  bool is_null(int c) const { return PQgetisnull(res_.get(), row_, c) != 0; }
  std::string text(int c) const;
  std::optional<std::int64_t> opt_i64(int c) const;
  std::optional<std::string> opt_text(int c) const;
  std::vector<std::uint8_t> blob(int c) const;  // bytea
  std::int64_t bytes(int c) const { return PQgetlength(res_.get(), row_, c); }

 private:
  Status execute(std::string_view what);
  struct Param {
    std::string value;
    bool null = true;
    bool binary = false;
  };
  Param& param(int i);

  Db* db_;
  std::string name_;
  std::vector<Param> params_;
  PgResult res_;
  int row_ = -1;
  bool executed_ = false;
};

class Db {
 public:
  explicit Db(std::unique_ptr<Conn> conn) : conn_(std::move(conn)) {}
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;

  PGconn* handle() const { return conn_->conn; }
  // Gives the connection back (for the pool); the Db is unusable after.
  std::unique_ptr<Conn> release() { return std::move(conn_); }

  Result<Stmt> prepare(const char* sql);
  // Runs one or more statements without parameters or results.
  Status exec(const char* sql, std::string_view what);
  // The id the last INSERT into an identity column got (lastval()).
  std::int64_t last_insert_id();
  std::int64_t changes() const { return changes_; }
  void set_changes(std::int64_t n) { changes_ = n; }
  bool in_transaction() const { return PQtransactionStatus(conn_->conn) != PQTRANS_IDLE; }
  // A broken connection (server restarted, network cut) is reset once at
  // the next call outside a transaction.
  Status ensure_connected(std::string_view what);

  // Runs fn inside a transaction (BEGIN, or a savepoint when already in
  // one); commits when fn's result is ok, else rolls back.
  template <class F>
  auto write(std::string_view what, F&& fn) -> decltype(fn()) {
    const bool outer = !in_transaction();
    if (outer) {
      if (Status st = ensure_connected(what); !st.ok()) return st.error();
    }
    if (Status st = exec(outer ? "BEGIN" : "SAVEPOINT w", what); !st.ok()) return st.error();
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
  std::unique_ptr<Conn> conn_;
  std::int64_t changes_ = 0;
  std::recursive_mutex mutex_;
};

// A new connection (not from the pool) to url after the same checks as
// open_pg_store (no password in the URL); no migration. For admin tools.
Result<std::unique_ptr<Conn>> open_connection(const std::string& url);

// "?" placeholders -> "$1".."$n" (outside quoted strings).
std::string number_placeholders(std::string_view sql);

}  // namespace grasplab::storage::detail::pg
