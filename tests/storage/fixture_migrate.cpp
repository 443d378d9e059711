// storage_fixture_migrate LOCATION VERSION: applies migrations 1..VERSION to
// an empty SQLite file or PostgreSQL database and stops there. Used only by
// tests/storage/fixtures/make_fixtures.sh to build the schema of a new
// frozen fixture (not built by default, not run by the tests).
#include <cstdio>
#include <cstdlib>
#include <string>

#include "grasplab/storage/pg_store.hpp"
#include "grasplab/storage/sqlite_store.hpp"

int main(int argc, char** argv) {
  using namespace grasplab::storage;
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s LOCATION VERSION (sqlite:<path> or postgresql://...)\n",
                 argv[0]);
    return 2;
  }
  const std::string location = argv[1];
  char* end = nullptr;
  const long version = std::strtol(argv[2], &end, 10);
  if (*argv[2] == '\0' || *end != '\0' || version < 1 || version > kSchemaVersion) {
    std::fprintf(stderr, "VERSION must be 1..%d, got '%s'\n", kSchemaVersion, argv[2]);
    return 2;
  }
  const grasplab::Status st = [&] {
    if (is_pg_location(location)) return pg_migrate_to_version(location, static_cast<int>(version));
    const std::string path = location.rfind("sqlite:", 0) == 0 ? location.substr(7) : location;
    return migrate_to_version(path, static_cast<int>(version));
  }();
  if (!st.ok()) {
    std::fprintf(stderr, "migrate %s to version %ld: %s\n", redact_location(location).c_str(),
                 version, st.error().to_string().c_str());
    return 1;
  }
  return 0;
}
