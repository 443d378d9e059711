// The PostgreSQL backend of the Store (store.hpp), on libpq. One connection
// per Store (taken from and given back to a per-process pool of idle
// connections of the same URL, with their prepared statements), so the
// server's one-Store-per-handler-thread pattern costs one connection per
// handler thread and opening a Store again is cheap. Many processes may
// share one database; every rule of docs/storage.md holds across them.
//
// Location: a libpq URL, "postgresql://user@host:port/dbname" or
// "postgres://..." (a unix socket: "postgresql:///dbname?host=/run/dir").
// A password in the URL is refused: it comes from PGPASSFILE (~/.pgpass),
// PGPASSWORD or peer authentication only, and never appears in a log line
// or an error message (redact_location()).
#pragma once

#include <memory>
#include <string>

#include "grasplab/core/result.hpp"
#include "grasplab/storage/sqlite_store.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::storage {

struct PgOptions {
  // How long a statement waits for a row or advisory lock held by another
  // connection before it answers "busy" (milliseconds, 1..600000).
  int lock_timeout_ms = 5000;
  // Apply pending migrations at open (under pg_advisory_lock); false: open
  // only an up-to-date database, else "conflict".
  bool migrate = true;
  // Connect timeout (seconds, 1..600).
  int connect_timeout_s = 10;
};

// true for "postgresql://..." and "postgres://...".
bool is_pg_location(const std::string& location);

// The location as it may be logged: a PostgreSQL URL without any password
// (user, host, port, database and options other than password kept); other
// locations unchanged.
std::string redact_location(const std::string& location);

// Opens a PostgreSQL store. Errors: invalid_argument (malformed URL, a
// password in it), io_error (cannot connect), busy, conflict (database
// from a newer grasplab).
Result<std::unique_ptr<Store>> open_pg_store(const std::string& url, const PgOptions& options = {});

// Applies migrations 1..version (only those not yet applied) and stops.
Status pg_migrate_to_version(const std::string& url, int version);

// Options for open_store(location, options): the part of the backend the
// location selects is used.
struct StoreOptions {
  SqliteOptions sqlite;
  PgOptions pg;
};
Result<std::unique_ptr<Store>> open_store(const std::string& location, const StoreOptions& options);

}  // namespace grasplab::storage
