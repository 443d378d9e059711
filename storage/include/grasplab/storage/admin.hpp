// Database administration for `grasplab admin`: status (schema version and
// row counts), migrate, and copying a whole lab between backends.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab::storage {

// Every table of the schema, parents before children (the copy order).
const std::vector<std::string>& lab_tables();

struct TableCount {
  std::string table;
  std::int64_t rows = 0;
};

struct StoreStatus {
  std::string backend;  // "sqlite" | "postgresql"
  int schema_version = 0;
  int known_version = 0;           // the version this build migrates to
  std::vector<TableCount> counts;  // tables that exist at schema_version
};

// Reads the status without migrating. location as for open_store.
Result<StoreStatus> store_status(const std::string& location);

// Applies pending migrations (open_store does the same at start); returns
// the schema version after.
Result<int> migrate_store(const std::string& location);

// Copies every table of a SQLite lab (from: "sqlite:PATH" or a path) into
// an empty PostgreSQL database (to: a postgresql:// URL): ids kept, blobs
// byte for byte, identity sequences advanced past the copied ids. The
// source is read in one read transaction (a consistent snapshot; a server
// may keep running on it); the target is written in one transaction, so a
// failed copy leaves it empty. Errors: conflict when the target has any
// row, or when the source's schema is not the current one (run
// `grasplab admin migrate` on it first); storage_error when the counts
// differ after the copy (then nothing is committed); not_supported for
// other directions. progress(table, rows) is called after each table.
Result<std::vector<TableCount>> copy_store(
    const std::string& from, const std::string& to,
    const std::function<void(const std::string&, std::int64_t)>& progress = {});

}  // namespace grasplab::storage
