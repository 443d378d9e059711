// The SQLite Store: opens the connection, sets the pragmas, migrates, and
// owns the repositories.
#include "grasplab/storage/sqlite_store.hpp"
#include "grasplab/storage/sqlite_durability.hpp"

#include "grasplab/storage/pg_store.hpp"

#include <filesystem>
#include <string>

#include "migrations.hpp"
#include "sqlite_repos.hpp"

namespace grasplab::storage {
namespace {

using detail::Db;

class SqliteStore final : public Store {
 public:
  SqliteStore() = default;

  Status open(const std::string& path, const SqliteOptions& o) {
    if (o.busy_timeout_ms < 0 || o.busy_timeout_ms > 600'000)
      return make_error("invalid_argument", "busy_timeout_ms must be in 0..600000",
                        "busy_timeout_ms");
    GL_TRY(db_.open(path, o.busy_timeout_ms));
    // WAL: readers do not block the writer; a commit is one append to the WAL.
    GL_TRY(db_.exec("PRAGMA journal_mode=WAL", "enable WAL"));
    GL_TRY(db_.exec("PRAGMA foreign_keys=ON", "enable foreign keys"));
    GL_TRY(
        db_.exec(o.sync == SyncMode::full ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL",
                 "set synchronous"));
    if (o.max_page_count > 0) {
      const std::string pragma = "PRAGMA max_page_count=" + std::to_string(o.max_page_count);
      GL_TRY(db_.exec(pragma.c_str(), "cap database size"));
    }
    // Verify that journal_mode really is WAL (e.g. not on some network fs).
    {
      GL_PREPARE(s, db_, "PRAGMA journal_mode");
      Result<bool> row = s.step("read journal mode");
      if (!row.ok()) return row.error();
      if (s.text(0) != "wal")
        return make_error("io_error", "the database file does not support WAL mode");
    }
    if (o.migrate) {
      GL_TRY(detail::migrate(db_, detail::known_schema_version()));
    } else {
      Result<int> v = detail::current_version(db_);
      if (!v.ok()) return v.error();
      if (*v != detail::known_schema_version())
        return make_error("conflict", "database schema version " + std::to_string(*v) + " is not " +
                                          std::to_string(detail::known_schema_version()));
    }
    users_ = detail::make_user_repository(db_);
    auth_ = detail::make_auth_repository(db_);
    studies_ = detail::make_study_repository(db_);
    environments_ = detail::make_environment_repository(db_);
    schedule_ = detail::make_schedule_repository(db_);
    sessions_ = detail::make_session_repository(db_);
    events_ = detail::make_event_log(db_);
    demonstrations_ = detail::make_demonstration_repository(db_);
    models_ = detail::make_model_repository(db_);
    runs_ = detail::make_learning_run_repository(db_);
    objects_ = detail::make_object_library(db_);
    leases_ = detail::make_lease_repository(db_);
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
    return detail::current_version(db_);
  }

  Result<std::string> integrity_check() override {
    GL_LOCK(db_);
    GL_PREPARE(s, db_, "PRAGMA integrity_check");
    std::string out;
    for (;;) {
      Result<bool> row = s.step("integrity check");
      if (!row.ok()) return row.error();
      if (!*row) break;
      if (!out.empty()) out += "\n";
      out += s.text(0);
    }
    return out;
  }

  std::string backend() const override { return "sqlite"; }

  // PRAGMA synchronous of this connection: 0 OFF, 1 NORMAL, 2 FULL, 3 EXTRA.
  Result<std::int64_t> synchronous() {
    GL_LOCK(db_);
    GL_PREPARE(s, db_, "PRAGMA synchronous");
    Result<bool> row = s.step("read synchronous");
    if (!row.ok()) return row.error();
    if (!*row) return make_error("internal", "PRAGMA synchronous returned nothing", "");
    return s.i64(0);
  }

 private:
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

}  // namespace

Result<std::unique_ptr<Store>> open_sqlite_store(const std::string& path,
                                                 const SqliteOptions& options) {
  if (path.empty()) return make_error("invalid_argument", "database path is empty", "path");
  auto store = std::make_unique<SqliteStore>();
  if (Status st = store->open(path, options); !st.ok()) return st.error();
  return std::unique_ptr<Store>(std::move(store));
}

Result<SyncMode> sqlite_sync_mode(Store& store) {
  auto* s = dynamic_cast<SqliteStore*>(&store);
  if (!s) return make_error("invalid_argument", "not a SQLite store", "store");
  Result<std::int64_t> v = s->synchronous();
  if (!v) return v.error();
  if (*v == 2) return SyncMode::full;
  if (*v == 1) return SyncMode::normal;
  return make_error("internal", "unexpected PRAGMA synchronous " + std::to_string(*v), "");
}

Status migrate_to_version(const std::string& path, int version) {
  if (version < 0 || version > kSchemaVersion)
    return make_error("invalid_argument", "version must be in 0.." + std::to_string(kSchemaVersion),
                      "version");
  Db db;
  GL_TRY(db.open(path, 5000));
  GL_TRY(db.exec("PRAGMA journal_mode=WAL", "enable WAL"));
  GL_TRY(db.exec("PRAGMA foreign_keys=ON", "enable foreign keys"));
  return detail::migrate(db, version);
}

Result<int> read_schema_version(const std::string& path) {
  // A missing file is version 0; do not create it just by asking.
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return 0;
  Db db;
  GL_TRY(db.open(path, 5000));
  return detail::current_version(db);
}

Result<std::unique_ptr<Store>> open_store(const std::string& location) {
  return open_store(location, StoreOptions{});
}

}  // namespace grasplab::storage
