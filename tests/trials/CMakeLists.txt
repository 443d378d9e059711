# trials: simulator grasp trials, simulated data sets, the learning runs on a
# real SQLite database, and the `grasplab learn` command line (compiled in
# from server/src/cli_learn.cpp, so the suite does not need the server).
grasplab_add_test(trials_tests
  SOURCES
    object_sets_test.cpp
    sim_grasp_tester_test.cpp
    learning_runs_test.cpp
    ungraspable_test.cpp
    cli_learn_test.cpp
    cli_learn_data_test.cpp
    ${PROJECT_SOURCE_DIR}/server/src/cli_learn.cpp
    ${PROJECT_SOURCE_DIR}/server/src/cli_learn_data.cpp
  LIBS grasplab_trials nlohmann_json::nlohmann_json)
target_include_directories(trials_tests PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
# the snapshot case runs the real binary (sim snapshot --clouds); the
# sanitizer build runs it from the normal build (GRASPLAB_BIN, deploy/test.sh)
if(TARGET grasplab AND NOT GRASPLAB_SANITIZE)
  add_dependencies(trials_tests grasplab)
endif()
