#include "pg_db.hpp"

#include <charconv>
#include <cstdlib>
#include <cstring>
#include <string>

namespace grasplab::storage::detail::pg {
namespace {

bool starts_with(const char* s, const char* prefix) {
  return s && std::strncmp(s, prefix, std::strlen(prefix)) == 0;
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

Error pg_error(PGconn* conn, const PGresult* res, std::string_view what) {
  const char* state = res ? PQresultErrorField(res, PG_DIAG_SQLSTATE) : nullptr;
  std::string detail;
  if (res && PQresultErrorField(res, PG_DIAG_MESSAGE_PRIMARY))
    detail = PQresultErrorField(res, PG_DIAG_MESSAGE_PRIMARY);
  else if (conn)
    detail = PQerrorMessage(conn);
  while (!detail.empty() && (detail.back() == '\n' || detail.back() == ' ')) detail.pop_back();
  const std::string msg = std::string(what) + ": " + detail;
  if (!state) {
    // No SQLSTATE: the connection failed (server gone, network cut).
    return make_error("io_error", msg);
  }
  const std::string_view s(state);
  if (s == "23505") return make_error("conflict", msg);
  if (s == "23503")
    return make_error("not_found", std::string(what) + ": a referenced row does not exist");
  if (s.substr(0, 2) == "23") return make_error("invalid_argument", msg);  // check, not null
  if (s.substr(0, 2) == "22") return make_error("invalid_argument", msg);  // data exception
  if (s == "P0001") return make_error("invalid_argument", msg);            // our triggers
  if (s == "40001" || s == "40P01" || s == "55P03" || s == "57014")
    return make_error("busy", std::string(what) +
                                  ": the database stayed locked for the whole lock timeout (" +
                                  detail + ")");
  if (s == "53100")
    return make_error("io_error",
                      std::string(what) + ": the database or disk is full; nothing was written");
  if (s.substr(0, 2) == "53" || s.substr(0, 2) == "08" || s.substr(0, 2) == "57" ||
      s.substr(0, 2) == "58")
    return make_error("io_error", msg);
  if (s == "XX001" || s == "XX002") return make_error("corrupt", msg);
  return make_error("storage_error", msg + " (SQLSTATE " + std::string(s) + ")");
}

std::string number_placeholders(std::string_view sql) {
  std::string out;
  out.reserve(sql.size() + 16);
  int n = 0;
  char quote = 0;
  for (char c : sql) {
    if (quote) {
      if (c == quote) quote = 0;
      out += c;
    } else if (c == '\'' || c == '"') {
      quote = c;
      out += c;
    } else if (c == '?') {
      out += '$';
      out += std::to_string(++n);
    } else {
      out += c;
    }
  }
  return out;
}

Stmt::Param& Stmt::param(int i) {
  const auto idx = static_cast<std::size_t>(i - 1);
  if (params_.size() <= idx) params_.resize(idx + 1);
  return params_[idx];
}

Stmt& Stmt::bind(int i, std::int64_t v) {
  Param& p = param(i);
  p.value = std::to_string(v);
  p.null = false;
  p.binary = false;
  return *this;
}
Stmt& Stmt::bind(int i, double v) {
  Param& p = param(i);
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);  // shortest exact form
  p.value.assign(buf, ec == std::errc() ? end : buf);
  p.null = false;
  p.binary = false;
  return *this;
}
Stmt& Stmt::bind(int i, std::string_view v) {
  Param& p = param(i);
  p.value.assign(v.data(), v.size());
  p.null = false;
  p.binary = false;
  return *this;
}
Stmt& Stmt::bind(int i, const std::optional<std::int64_t>& v) {
  return v ? bind(i, *v) : bind_null(i);
}
Stmt& Stmt::bind(int i, const std::optional<std::string>& v) {
  return v ? bind(i, std::string_view(*v)) : bind_null(i);
}
Stmt& Stmt::bind_blob(int i, std::span<const std::uint8_t> v) {
  Param& p = param(i);
  p.value.assign(reinterpret_cast<const char*>(v.data()), v.size());
  p.null = false;
  p.binary = true;
  return *this;
}
Stmt& Stmt::bind_null(int i) {
  Param& p = param(i);
  p.value.clear();
  p.null = true;
  p.binary = false;
  return *this;
}

Status Stmt::execute(std::string_view what) {
  executed_ = true;
  const int n = static_cast<int>(params_.size());
  std::vector<const char*> values(params_.size());
  std::vector<int> lengths(params_.size());
  std::vector<int> formats(params_.size());
  for (std::size_t i = 0; i < params_.size(); ++i) {
    const Param& p = params_[i];
    values[i] = p.null ? nullptr : p.value.data();
    lengths[i] = static_cast<int>(p.value.size());
    formats[i] = p.binary ? 1 : 0;
  }
  PGconn* c = db_->handle();
  res_.reset(PQexecPrepared(c, name_.c_str(), n, values.data(), lengths.data(), formats.data(), 0));
  const ExecStatusType st = res_ ? PQresultStatus(res_.get()) : PGRES_FATAL_ERROR;
  if (st != PGRES_TUPLES_OK && st != PGRES_COMMAND_OK) {
    Error e = pg_error(c, res_.get(), what);
    res_.reset();
    return e;
  }
  const char* affected = PQcmdTuples(res_.get());
  db_->set_changes(affected && *affected ? std::strtoll(affected, nullptr, 10) : 0);
  row_ = -1;
  return ok_status();
}

Result<bool> Stmt::step(std::string_view what) {
  if (!executed_) {
    if (Status st = execute(what); !st.ok()) return st.error();
  }
  if (!res_) return false;
  if (row_ + 1 >= PQntuples(res_.get())) {
    row_ = PQntuples(res_.get());
    return false;
  }
  ++row_;
  return true;
}

Status Stmt::run(std::string_view what) {
  if (!executed_) return execute(what);
  return ok_status();
}

std::int64_t Stmt::i64(int c) const {
  const char* v = PQgetvalue(res_.get(), row_, c);
  if (!v || !*v) return 0;
  // count()/sum() may come back as numeric ("12"), never with a fraction
  // where we read integers.
  return std::strtoll(v, nullptr, 10);
}
double Stmt::f64(int c) const {
  const char* v = PQgetvalue(res_.get(), row_, c);
  if (!v || !*v) return 0.0;
  return std::strtod(v, nullptr);
}
std::string Stmt::text(int c) const {
  if (is_null(c)) return {};
  return std::string(PQgetvalue(res_.get(), row_, c),
                     static_cast<std::size_t>(PQgetlength(res_.get(), row_, c)));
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
  if (is_null(c)) return {};
  // bytea in text form: "\x" then two hex digits per byte.
  const char* v = PQgetvalue(res_.get(), row_, c);
  const std::size_t len = static_cast<std::size_t>(PQgetlength(res_.get(), row_, c));
  if (len < 2 || v[0] != '\\' || v[1] != 'x') return {};
  std::vector<std::uint8_t> out((len - 2) / 2);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const int hi = hex_value(v[2 + 2 * i]);
    const int lo = hex_value(v[3 + 2 * i]);
    if (hi < 0 || lo < 0) return {};
    out[i] = static_cast<std::uint8_t>(hi * 16 + lo);
  }
  return out;
}

Status Db::ensure_connected(std::string_view what) {
  if (PQstatus(conn_->conn) == CONNECTION_OK) return ok_status();
  PQreset(conn_->conn);
  conn_->prepared.clear();
  if (PQstatus(conn_->conn) != CONNECTION_OK)
    return make_error("io_error", std::string(what) + ": the database connection is lost: " +
                                      PQerrorMessage(conn_->conn));
  return ok_status();
}

Result<Stmt> Db::prepare(const char* sql) {
  if (!in_transaction()) {
    if (Status st = ensure_connected("prepare statement"); !st.ok()) return st.error();
  }
  auto it = conn_->prepared.find(std::string_view(sql));
  if (it != conn_->prepared.end()) return Stmt(this, it->second);
  const std::string name = "s" + std::to_string(conn_->prepared.size() + 1);
  const std::string text = number_placeholders(sql);
  PgResult r(PQprepare(conn_->conn, name.c_str(), text.c_str(), 0, nullptr));
  if (!r || PQresultStatus(r.get()) != PGRES_COMMAND_OK)
    return pg_error(conn_->conn, r.get(), "prepare statement");
  conn_->prepared.emplace(std::string(sql), name);
  return Stmt(this, name);
}

Status Db::exec(const char* sql, std::string_view what) {
  PgResult r(PQexec(conn_->conn, sql));
  const ExecStatusType st = r ? PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
  if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) return pg_error(conn_->conn, r.get(), what);
  // COMMIT of a transaction that had failed answers ROLLBACK without error.
  if (std::strcmp(sql, "COMMIT") == 0 && starts_with(PQcmdStatus(r.get()), "ROLLBACK"))
    return make_error("storage_error",
                      std::string(what) + ": the transaction had failed and was rolled back");
  return ok_status();
}

std::int64_t Db::last_insert_id() {
  PgResult r(PQexec(conn_->conn, "SELECT lastval()"));
  if (!r || PQresultStatus(r.get()) != PGRES_TUPLES_OK || PQntuples(r.get()) != 1) return 0;
  return std::strtoll(PQgetvalue(r.get(), 0, 0), nullptr, 10);
}

void Db::rollback(bool outer) {
  if (outer) {
    if (in_transaction()) PgResult(PQexec(conn_->conn, "ROLLBACK"));
  } else {
    PgResult(PQexec(conn_->conn, "ROLLBACK TO SAVEPOINT w"));
    PgResult(PQexec(conn_->conn, "RELEASE SAVEPOINT w"));
  }
}

}  // namespace grasplab::storage::detail::pg
