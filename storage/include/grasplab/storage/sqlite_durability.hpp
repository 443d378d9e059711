// What a SQLite store's connection promises about durability, read back
// from SQLite itself (PRAGMA synchronous), for tests and `admin status`:
// a SIGKILL test cannot tell a missing fsync (the page cache survives the
// kill), so it also checks the mode the writer really runs with.
#pragma once

#include "grasplab/core/result.hpp"
#include "grasplab/storage/sqlite_store.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::storage {

// The connection's sync mode. Errors: invalid_argument (not a SQLite
// store), internal (a mode grasplab never sets: OFF or EXTRA).
Result<SyncMode> sqlite_sync_mode(Store& store);

}  // namespace grasplab::storage
