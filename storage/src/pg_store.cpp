// The PostgreSQL Store: URL checks, the per-process connection pool,
// session settings, migrations, and the repositories.
#include "grasplab/storage/pg_store.hpp"

#include <unistd.h>

#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "pg_migrations.hpp"
#include "pg_repos.hpp"

namespace grasplab::storage {
namespace {

using detail::pg::Conn;
using detail::pg::Db;

constexpr std::size_t kMaxUrlBytes = 4096;
// Idle connections kept per URL (a server keeps one per handler thread,
// at most 64, in use; these are the ones returned by closed Stores).
constexpr std::size_t kMaxIdlePerUrl = 64;

struct ConninfoDeleter {
  void operator()(PQconninfoOption* o) const { PQconninfoFree(o); }
};

// Parses a URL with libpq's own parser; the options by keyword.
Result<std::map<std::string, std::string>> parse_url(const std::string& url) {
  char* err = nullptr;
  std::unique_ptr<PQconninfoOption, ConninfoDeleter> opts(PQconninfoParse(url.c_str(), &err));
  if (!opts) {
    std::string why = err ? err : "out of memory";
    if (err) PQfreemem(err);
    while (!why.empty() && why.back() == '\n') why.pop_back();
    // libpq's message quotes no password (it names the bad part only).
    return make_error("invalid_argument", "malformed PostgreSQL URL: " + why, "db");
  }
  std::map<std::string, std::string> out;
  for (PQconninfoOption* o = opts.get(); o->keyword; ++o)
    if (o->val && *o->val) out[o->keyword] = o->val;
  return out;
}

void discard_notice(void*, const char*) {}

// Idle connections per URL, owned by this process. After fork() the child
// must not use (or close: that would end the parent's session) the
// parent's sockets, so a pool seen from another pid forgets them.
class Pool {
 public:
  std::unique_ptr<Conn> take(const std::string& url) {
    std::lock_guard lock(mu_);
    check_pid();
    auto it = idle_.find(url);
    if (it == idle_.end() || it->second.empty()) return nullptr;
    std::unique_ptr<Conn> c = std::move(it->second.back());
    it->second.pop_back();
    return c;
  }
  void give(const std::string& url, std::unique_ptr<Conn> c) {
    if (!c || !c->conn) return;
    if (PQstatus(c->conn) != CONNECTION_OK || PQtransactionStatus(c->conn) != PQTRANS_IDLE)
      return;  // closed by ~Conn
    std::lock_guard lock(mu_);
    check_pid();
    auto& v = idle_[url];
    if (v.size() < kMaxIdlePerUrl) v.push_back(std::move(c));
  }
  bool migrated(const std::string& url) {
    std::lock_guard lock(mu_);
    check_pid();
    return migrated_.count(url) != 0;
  }
  void set_migrated(const std::string& url) {
    std::lock_guard lock(mu_);
    migrated_.insert(url);
  }

 private:
  void check_pid() {
    if (pid_ == getpid()) return;
    for (auto& [url, v] : idle_)
      for (auto& c : v) c->conn = nullptr;  // the parent's: leave them alone
    idle_.clear();
    pid_ = getpid();
  }
  std::mutex mu_;
  pid_t pid_ = getpid();
  std::map<std::string, std::vector<std::unique_ptr<Conn>>> idle_;
  std::set<std::string> migrated_;
};

Pool& pool() {
  static Pool* p = new Pool;  // never destroyed: Stores may outlive statics
  return *p;
}

Result<std::unique_ptr<Conn>> connect(const std::string& url, const PgOptions& o) {
  if (std::unique_ptr<Conn> c = pool().take(url)) return c;
  const std::string timeout = std::to_string(o.connect_timeout_s);
  const char* keys[] = {"dbname", "fallback_application_name", "connect_timeout", nullptr};
  const char* vals[] = {url.c_str(), "grasplab", timeout.c_str(), nullptr};
  auto c = std::make_unique<Conn>();
  c->conn = PQconnectdbParams(keys, vals, 1);
  if (!c->conn) return make_error("io_error", "cannot connect to " + redact_location(url));
  if (PQstatus(c->conn) != CONNECTION_OK) {
    std::string why = PQerrorMessage(c->conn);
    while (!why.empty() && (why.back() == '\n' || why.back() == ' ')) why.pop_back();
    return make_error("io_error", "cannot connect to " + redact_location(url) + ": " + why, "db");
  }
  PQsetNoticeProcessor(c->conn, discard_notice, nullptr);
  return c;
}

class PgStore final : public Store {
 public:
  PgStore(std::string url, std::unique_ptr<Conn> conn)
      : url_(std::move(url)), db_(std::move(conn)) {}
  ~PgStore() override {
    if (db_.in_transaction()) db_.rollback(true);
    pool().give(url_, db_.release());
  }

  Status open(const PgOptions& o) {
    const std::string set = "SET lock_timeout = " + std::to_string(o.lock_timeout_ms) +
                            "; SET client_min_messages = warning; SET TIME ZONE 'UTC'";
    GL_TRY(db_.exec(set.c_str(), "configure the session"));
    if (o.migrate) {
      if (!pool().migrated(url_)) {
        GL_TRY(detail::pg::migrate(db_, detail::pg::known_schema_version()));
        pool().set_migrated(url_);
      }
    } else {
      Result<int> v = detail::pg::current_version(db_);
      if (!v.ok()) return v.error();
      if (*v != detail::pg::known_schema_version())
        return make_error("conflict", "database schema version " + std::to_string(*v) + " is not " +
                                          std::to_string(detail::pg::known_schema_version()));
    }
    users_ = detail::pg::make_user_repository(db_);
    auth_ = detail::pg::make_auth_repository(db_);
    studies_ = detail::pg::make_study_repository(db_);
    environments_ = detail::pg::make_environment_repository(db_);
    schedule_ = detail::pg::make_schedule_repository(db_);
    sessions_ = detail::pg::make_session_repository(db_);
    events_ = detail::pg::make_event_log(db_);
    demonstrations_ = detail::pg::make_demonstration_repository(db_);
    models_ = detail::pg::make_model_repository(db_);
    runs_ = detail::pg::make_learning_run_repository(db_);
    objects_ = detail::pg::make_object_library(db_);
    leases_ = detail::pg::make_lease_repository(db_);
    return ok_status();
  }

  UserRepository& users() override { return *users_; }
  AuthRepository& auth() override { return *auth_; }
  StudyRepository& studies() override { return *studies_; }
  EnvironmentRepository& environments() override { return *environments_; }
  ScheduleRepository& schedule() override { return *schedule_; }
  SessionRepository& sessions() override { return *sessions_; }
  EventLog& events() override { return *events_; }
  DemonstrationRepository& demonstrations() override { return *demonstrations_; }
  ModelRepository& models() override { return *models_; }
  LearningRunRepository& runs() override { return *runs_; }
  ObjectLibraryRepository& objects() override { return *objects_; }
  LeaseRepository& leases() override { return *leases_; }

  Status transaction(const std::function<Status()>& body) override {
    GL_LOCK(db_);
    return db_.write("transaction", [&]() -> Status {
      try {
        return body();
      } catch (const std::exception& e) {
        return make_error("internal", std::string("transaction body threw: ") + e.what());
      } catch (...) {
        return make_error("internal", "transaction body threw");
      }
    });
  }

  Result<int> schema_version() override {
    GL_LOCK(db_);
    return detail::pg::current_version(db_);
  }

  // PostgreSQL checks its pages itself (checksums when the cluster has
  // them); here: the schema is complete and every foreign key is valid.
  Result<std::string> integrity_check() override {
    GL_LOCK(db_);
    std::string out;
    Result<int> v = detail::pg::current_version(db_);
    if (!v.ok()) return v.error();
    if (*v != detail::pg::known_schema_version())
      out += "schema version " + std::to_string(*v) + " is not " +
             std::to_string(detail::pg::known_schema_version());
    PG_PREPARE(s, db_,
               "SELECT conrelid::regclass::text, conname FROM pg_constraint "
               "WHERE contype = 'f' AND NOT convalidated AND connamespace = "
               "current_schema()::regnamespace ORDER BY 1, 2");
    for (;;) {
      Result<bool> row = s.step("integrity check");
      if (!row.ok()) return row.error();
      if (!*row) break;
      if (!out.empty()) out += "\n";
      out += "foreign key " + s.text(1) + " of " + s.text(0) + " is not validated";
    }
    return out.empty() ? std::string("ok") : out;
  }

  std::string backend() const override { return "postgresql"; }

 private:
  std::string url_;
  Db db_;
  std::unique_ptr<UserRepository> users_;
  std::unique_ptr<AuthRepository> auth_;
  std::unique_ptr<StudyRepository> studies_;
  std::unique_ptr<EnvironmentRepository> environments_;
  std::unique_ptr<ScheduleRepository> schedule_;
  std::unique_ptr<SessionRepository> sessions_;
  std::unique_ptr<EventLog> events_;
  std::unique_ptr<DemonstrationRepository> demonstrations_;
  std::unique_ptr<ModelRepository> models_;
  std::unique_ptr<LearningRunRepository> runs_;
  std::unique_ptr<ObjectLibraryRepository> objects_;
  std::unique_ptr<LeaseRepository> leases_;
};

Status check_url(const std::string& url) {
  if (!is_pg_location(url))
    return make_error("invalid_argument", "a PostgreSQL URL starts with postgresql://", "db");
  if (url.size() > kMaxUrlBytes)
    return make_error("invalid_argument", "the database URL is longer than 4096 bytes", "db");
  auto opts = parse_url(url);
  if (!opts.ok()) return opts.error();
  if (opts->count("password"))
    return make_error("invalid_argument",
                      "the database URL " + redact_location(url) +
                          " contains a password; give it in PGPASSFILE (~/.pgpass) or "
                          "PGPASSWORD, or use peer authentication",
                      "db");
  return ok_status();
}

}  // namespace

bool is_pg_location(const std::string& location) {
  return location.rfind("postgresql://", 0) == 0 || location.rfind("postgres://", 0) == 0;
}

std::string redact_location(const std::string& location) {
  if (!is_pg_location(location)) return location;
  auto opts = parse_url(location);
  if (!opts.ok()) return "postgresql://(malformed URL)";
  std::string out = "postgresql://";
  auto get = [&](const char* k) -> std::string {
    auto it = opts->find(k);
    return it == opts->end() ? std::string() : it->second;
  };
  const std::string host = get("host"), port = get("port"), user = get("user");
  const bool socket = !host.empty() && host[0] == '/';
  if (!user.empty()) out += user + "@";
  if (!socket) out += host;
  if (!port.empty() && !socket) out += ":" + port;
  out += "/" + get("dbname");
  std::string query;
  for (const auto& [k, v] : *opts) {
    if (k == "password" || k == "dbname" || k == "user" || (k == "host" && !socket) ||
        (k == "port" && !socket))
      continue;
    query += (query.empty() ? "?" : "&") + k + "=" + v;
  }
  return out + query;
}

Result<std::unique_ptr<Store>> open_pg_store(const std::string& url, const PgOptions& options) {
  if (options.lock_timeout_ms < 1 || options.lock_timeout_ms > 600'000)
    return make_error("invalid_argument", "lock_timeout_ms must be in 1..600000",
                      "lock_timeout_ms");
  if (options.connect_timeout_s < 1 || options.connect_timeout_s > 600)
    return make_error("invalid_argument", "connect_timeout_s must be in 1..600",
                      "connect_timeout_s");
  GL_TRY(check_url(url));
  auto conn = connect(url, options);
  if (!conn.ok()) return conn.error();
  auto store = std::make_unique<PgStore>(url, std::move(*conn));
  if (Status st = store->open(options); !st.ok()) return st.error();
  return std::unique_ptr<Store>(std::move(store));
}

Status pg_migrate_to_version(const std::string& url, int version) {
  if (version < 0 || version > detail::pg::known_schema_version())
    return make_error("invalid_argument",
                      "version must be in 0.." + std::to_string(detail::pg::known_schema_version()),
                      "version");
  GL_TRY(check_url(url));
  auto conn = connect(url, {});
  if (!conn.ok()) return conn.error();
  Db db(std::move(*conn));
  return detail::pg::migrate(db, version);
}

Result<std::unique_ptr<Store>> open_store(const std::string& location,
                                          const StoreOptions& options) {
  constexpr std::string_view kSqlite = "sqlite:";
  if (is_pg_location(location)) return open_pg_store(location, options.pg);
  if (location.rfind(kSqlite, 0) == 0)
    return open_sqlite_store(location.substr(kSqlite.size()), options.sqlite);
  return open_sqlite_store(location, options.sqlite);
}

namespace detail::pg {
Result<std::unique_ptr<Conn>> open_connection(const std::string& url) {
  GL_TRY(check_url(url));
  PgOptions o;
  const std::string timeout = std::to_string(o.connect_timeout_s);
  const char* keys[] = {"dbname", "fallback_application_name", "connect_timeout", nullptr};
  const char* vals[] = {url.c_str(), "grasplab", timeout.c_str(), nullptr};
  auto c = std::make_unique<Conn>();
  c->conn = PQconnectdbParams(keys, vals, 1);
  if (!c->conn || PQstatus(c->conn) != CONNECTION_OK) {
    std::string why = c->conn ? PQerrorMessage(c->conn) : "out of memory";
    while (!why.empty() && (why.back() == '\n' || why.back() == ' ')) why.pop_back();
    return make_error("io_error", "cannot connect to " + redact_location(url) + ": " + why, "db");
  }
  PQsetNoticeProcessor(c->conn, discard_notice, nullptr);
  return c;
}
}  // namespace detail::pg

}  // namespace grasplab::storage
