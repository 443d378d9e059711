// Internal: factories of the SQLite repositories. Each repository shares
// the store's connection; every public call holds the connection's mutex.
#pragma once

#include <memory>

#include "grasplab/storage/store.hpp"
#include "sqlite_db.hpp"

namespace grasplab::storage::detail {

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

// Helpers shared by the repository sources.
#define GL_TRY(expr)                                      \
  do {                                                    \
    if (auto _st = (expr); !_st.ok()) return _st.error(); \
  } while (0)

#define GL_LOCK(db) std::lock_guard<std::recursive_mutex> _lock((db).mutex())

}  // namespace grasplab::storage::detail

#define GL_PREPARE(var, db, sql)                           \
  auto var##_prepared = (db).prepare(sql);                 \
  if (!var##_prepared.ok()) return var##_prepared.error(); \
  ::grasplab::storage::detail::Stmt& var = *var##_prepared

namespace grasplab::storage::detail {
inline Error not_found(std::string what) {
  return make_error("not_found", std::move(what));
}
}  // namespace grasplab::storage::detail
