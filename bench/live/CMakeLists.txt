# live benchmarks: programs that print figures (never pass/fail).
add_executable(bench_live_worker bench_live_worker.cpp)
target_link_libraries(bench_live_worker PRIVATE grasplab_live Threads::Threads)
