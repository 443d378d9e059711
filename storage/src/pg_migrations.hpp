// Internal: the PostgreSQL schema migrations (pg_migrations.cpp).
#pragma once

#include "grasplab/core/result.hpp"
#include "pg_repos.hpp"

namespace grasplab::storage::detail::pg {

int known_schema_version();
// 0 when the database has no schema_migrations table yet.
Result<int> current_version(Db& db);
// Applies migrations up to target under the migration advisory lock.
Status migrate(Db& db, int target);

}  // namespace grasplab::storage::detail::pg
