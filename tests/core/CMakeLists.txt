grasplab_add_test(core_tests SOURCES point_cloud_test.cpp LIBS grasplab_core)
