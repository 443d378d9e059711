# Benchmarks of trials/ (programs that print figures).
add_executable(bench_trials bench_trials.cpp)
target_link_libraries(bench_trials PRIVATE grasplab_trials)
add_executable(bench_evaluation bench_evaluation.cpp)
target_link_libraries(bench_evaluation PRIVATE grasplab_trials)
