# trials: where the learning core meets the simulator. Simulator-backed
# grasp trials (GraspTester), simulated data sets with ground truth
# (demonstrations recorded in a real database), the 29-object set, and the
# evaluation run behind `grasplab learn evaluate`. learning/ stays free of sim.
add_library(grasplab_trials STATIC
  src/object_sets.cpp
  src/trial_scene.cpp
  src/sim_grasp_tester.cpp
  src/demonstration_generator.cpp
  src/merge_pairs.cpp
  src/learning_runs.cpp
  src/fresh_scenes.cpp
  src/object_intake.cpp
  src/private_files.cpp
  src/demonstration_import.cpp
)
# libpng: the object library's preview images (object_intake.cpp).
pkg_check_modules(TRIALS_PNG REQUIRED IMPORTED_TARGET libpng)
target_include_directories(grasplab_trials PUBLIC include)
target_link_libraries(grasplab_trials
  PUBLIC grasplab_core grasplab_sim grasplab_learning grasplab_storage Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads PkgConfig::TRIALS_PNG)
