// Internal: factories of the PostgreSQL repositories. Each repository
// shares the store's connection; every public call holds its mutex.
// The SQL differs from the SQLite backend where PostgreSQL needs explicit
// locks for a rule that SQLite's single writer gives for free (see
// docs/storage.md, "Cross-process rules").
#pragma once

#include <memory>

#include "grasplab/storage/store.hpp"
#include "pg_db.hpp"

namespace grasplab::storage::detail::pg {

std::unique_ptr<UserRepository> make_user_repository(Db& db);
std::unique_ptr<AuthRepository> make_auth_repository(Db& db);
std::unique_ptr<StudyRepository> make_study_repository(Db& db);
std::unique_ptr<EnvironmentRepository> make_environment_repository(Db& db);
std::unique_ptr<ScheduleRepository> make_schedule_repository(Db& db);
std::unique_ptr<SessionRepository> make_session_repository(Db& db);
std::unique_ptr<EventLog> make_event_log(Db& db);
std::unique_ptr<DemonstrationRepository> make_demonstration_repository(Db& db);
std::unique_ptr<ModelRepository> make_model_repository(Db& db);
std::unique_ptr<LearningRunRepository> make_learning_run_repository(Db& db);
std::unique_ptr<ObjectLibraryRepository> make_object_library(Db& db);  // object_library.cpp
std::unique_ptr<LeaseRepository> make_lease_repository(Db& db);        // leases.cpp

// Keys of transaction-scoped advisory locks (pg_advisory_xact_lock(k1, k2)).
inline constexpr int kLockClassEvents = 0x67'6c'65;  // the event log's append order
// The session-level lock held while migrating (pg_advisory_lock(k)).
inline constexpr long long kMigrationLock = 0x67'72'61'73'70'6c'61'62LL;  // "grasplab"

inline Error not_found(std::string what) {
  return make_error("not_found", std::move(what));
}

}  // namespace grasplab::storage::detail::pg

#ifndef GL_TRY
#define GL_TRY(expr)                                      \
  do {                                                    \
    if (auto _st = (expr); !_st.ok()) return _st.error(); \
  } while (0)
#endif

#ifndef GL_LOCK
#define GL_LOCK(db) std::lock_guard<std::recursive_mutex> _lock((db).mutex())
#endif

#define PG_PREPARE(var, db, sql)                           \
  auto var##_prepared = (db).prepare(sql);                 \
  if (!var##_prepared.ok()) return var##_prepared.error(); \
  ::grasplab::storage::detail::pg::Stmt& var = *var##_prepared
