# Benchmarks of trials/ (programs that print figures).
add_executable(bench_trials bench_trials.cpp)
target_link_libraries(bench_trials PRIVATE grasplab_trials)
add_executable(bench_evaluation bench_evaluation.cpp)
target_link_libraries(bench_evaluation PRIVATE grasplab_trials)
# right poses of pairwise registration on simulator views (strict truth test)
add_executable(bench_pair_pose bench_pair_pose.cpp)
target_link_libraries(bench_pair_pose PRIVATE grasplab_trials)
# recognition (label and pose) on fresh cluttered scenes
add_executable(bench_fresh_scenes bench_fresh_scenes.cpp)
target_link_libraries(bench_fresh_scenes PRIVATE grasplab_trials)
