# Benchmarks of storage/ (programs that print figures).
add_executable(bench_storage bench_storage.cpp)
target_link_libraries(bench_storage PRIVATE grasplab_storage Threads::Threads)

# Both backends side by side; starts its own PostgreSQL cluster with the
# storage tests' helper (or --pg URL).
add_executable(bench_backends bench_backends.cpp ${PROJECT_SOURCE_DIR}/tests/storage/pg_test_cluster.cpp)
target_link_libraries(bench_backends PRIVATE grasplab_storage PkgConfig::LIBPQ GTest::gtest Threads::Threads)
