# storage: the database (schema, migrations, typed repositories, exports).
# Public headers (include/grasplab/storage) show no SQLite or libpq types;
# the SQLite backend lives in src/sqlite_*.cpp, PostgreSQL in src/pg_*.cpp.
pkg_check_modules(ZLIB REQUIRED IMPORTED_TARGET zlib)
# libarchive reads uploaded object archives (.zip, .tar.gz): object_archive.cpp only.
pkg_check_modules(LIBARCHIVE REQUIRED IMPORTED_TARGET GLOBAL libarchive)
add_library(grasplab_storage STATIC
  src/records.cpp
  src/validate.cpp
  src/sqlite_db.cpp
  src/migrations.cpp
  src/sqlite_store.cpp
  src/sqlite_accounts.cpp
  src/sqlite_studies.cpp
  src/sqlite_schedule.cpp
  src/sqlite_sessions.cpp
  src/sqlite_data.cpp
  src/pg_db.cpp
  src/pg_migrations.cpp
  src/pg_store.cpp
  src/pg_accounts.cpp
  src/pg_studies.cpp
  src/pg_schedule.cpp
  src/pg_sessions.cpp
  src/pg_data.cpp
  src/admin.cpp
  src/db_writer.cpp
  src/export.cpp
  src/tar_gz.cpp
  src/object_library.cpp
  src/leases.cpp
  src/object_archive.cpp
)
target_include_directories(grasplab_storage PUBLIC include)
target_link_libraries(grasplab_storage
  PUBLIC grasplab_core Threads::Threads
  PRIVATE PkgConfig::SQLITE3 PkgConfig::LIBPQ PkgConfig::ZLIB PkgConfig::LIBARCHIVE nlohmann_json::nlohmann_json)
