# storage tests: real SQLite files in temporary directories and a real
# PostgreSQL 15 cluster per test process (pg_test_cluster.cpp).
# The durability test starts storage_durability_child and SIGKILLs it.
add_executable(storage_durability_child durability_child.cpp)
target_link_libraries(storage_durability_child PRIVATE grasplab_storage GTest::gtest Threads::Threads)

grasplab_add_test(storage_tests
  SOURCES repositories_test.cpp migrations_test.cpp bad_input_test.cpp concurrency_test.cpp
          db_writer_test.cpp durability_test.cpp export_test.cpp pg_test_cluster.cpp
          cross_process_test.cpp admin_test.cpp crowd_test.cpp object_library_test.cpp
          object_archive_test.cpp migration_fixtures_test.cpp
  LIBS grasplab_storage PkgConfig::SQLITE3 PkgConfig::LIBPQ PkgConfig::LIBARCHIVE nlohmann_json::nlohmann_json)
target_compile_definitions(storage_tests PRIVATE
  GRASPLAB_DURABILITY_CHILD="$<TARGET_FILE:storage_durability_child>")
add_dependencies(storage_tests storage_durability_child)

# The schema builder of tests/storage/fixtures/make_fixtures.sh (frozen
# fixtures of every schema version). Not built by default: fixtures are made
# once per new schema version, never by the tests.
add_executable(storage_fixture_migrate EXCLUDE_FROM_ALL fixture_migrate.cpp)
target_link_libraries(storage_fixture_migrate PRIVATE grasplab_storage)
