# trials: simulator grasp trials, simulated data sets, the learning runs on a
# real SQLite database, and the `grasplab learn` command line (the
# grasplab_cli_learn library of cli/, so the suite does not need the server).
grasplab_add_test(trials_tests
  SOURCES
    object_sets_test.cpp
    sim_grasp_tester_test.cpp
    learning_runs_test.cpp
    ungraspable_test.cpp
    cli_learn_test.cpp
    cli_learn_data_test.cpp
    ../support/object_files.cpp
  LIBS grasplab_cli_learn grasplab_trials nlohmann_json::nlohmann_json PkgConfig::LIBARCHIVE PkgConfig::TESTS_PNG)
# the snapshot case runs the real binary (sim snapshot --clouds); the
# sanitizer build runs it from the normal build (GRASPLAB_BIN, deploy/test.sh)
if(TARGET grasplab AND NOT GRASPLAB_SANITIZE)
  add_dependencies(trials_tests grasplab)
endif()

# the object library's intake and `grasplab objects` (the
# grasplab_cli_objects library of cli/); its own suite, so it does not wait for the
# grasplab binary. libpng (TESTS_PNG, tests/CMakeLists.txt): the test writes a
# texture and reads the previews.
grasplab_add_test(object_library_tests
  SOURCES object_intake_test.cpp ../support/object_files.cpp
  LIBS grasplab_cli_objects grasplab_trials nlohmann_json::nlohmann_json PkgConfig::LIBARCHIVE PkgConfig::TESTS_PNG)
