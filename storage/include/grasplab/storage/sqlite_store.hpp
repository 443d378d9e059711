// The SQLite backend of the Store (store.hpp). One connection per Store; a
// file may be opened by many Stores in many threads and processes at once
// (WAL mode: readers never block the writer, one writer at a time).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "grasplab/core/result.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::storage {

// The number of migrations this build knows (= schema version after open).
inline constexpr int kSchemaVersion = 10;

enum class SyncMode {
  // fsync of the WAL at every COMMIT: a committed transaction survives a
  // process kill, an OS crash and a power cut. The default.
  full,
  // fsync only at checkpoints: survives a process kill (kill -9), but the
  // last commits can be lost on an OS crash or power cut.
  normal,
};

struct SqliteOptions {
  // How long a call waits for another connection's write lock before it
  // answers "busy" (milliseconds, 0..600000).
  int busy_timeout_ms = 5000;
  SyncMode sync = SyncMode::full;
  // Apply pending migrations at open (false: open only an up-to-date file,
  // else "conflict"). Tests use migrate_to_version to build older schemas.
  bool migrate = true;
  // Optional cap on the database size in pages (0 = no cap). Writes beyond
  // it fail with io_error like a full disk does.
  std::int64_t max_page_count = 0;
};

// Opens (creating if missing) the database file at path, enables WAL,
// foreign keys, the busy timeout and the sync mode, and applies pending
// migrations. Errors: io_error (cannot open/create), corrupt (not a
// database), busy, conflict (file from a newer grasplab: schema version
// above kSchemaVersion).
Result<std::unique_ptr<Store>> open_sqlite_store(const std::string& path,
                                                 const SqliteOptions& options = {});

// Applies migrations 1..version (only those not yet applied) to the file at
// path and stops there. For tests and tools that need an older schema.
Status migrate_to_version(const std::string& path, int version);

// Schema version of a file without migrating it (0 = empty file).
Result<int> read_schema_version(const std::string& path);

}  // namespace grasplab::storage
