// Internal: versioned schema migrations of the SQLite backend.
#pragma once

#include "grasplab/core/result.hpp"
#include "sqlite_db.hpp"

namespace grasplab::storage::detail {

int known_schema_version();
// Highest applied migration (0 for an empty file).
Result<int> current_version(Db& db);
// Applies migrations (current, target] in one transaction; conflict when
// the file is newer than this build.
Status migrate(Db& db, int target);

}  // namespace grasplab::storage::detail
