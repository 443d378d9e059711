# Benchmarks of sim/ (programs that print figures).
add_subdirectory(perception)

add_executable(bench_physics bench_physics.cpp)
target_link_libraries(bench_physics PRIVATE grasplab_sim)
