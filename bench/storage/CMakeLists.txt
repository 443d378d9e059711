# Benchmarks of storage/ (programs that print figures).
add_executable(bench_storage bench_storage.cpp)
target_link_libraries(bench_storage PRIVATE grasplab_storage Threads::Threads)
