# live benchmarks: programs that print figures (never pass/fail).
add_executable(bench_live_worker bench_live_worker.cpp)
target_link_libraries(bench_live_worker PRIVATE grasplab_live Threads::Threads)
add_executable(bench_camera_cost bench_camera_cost.cpp)
target_link_libraries(bench_camera_cost PRIVATE grasplab_live Threads::Threads)
