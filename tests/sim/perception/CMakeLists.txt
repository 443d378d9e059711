pkg_check_modules(PERCEPTION_TEST_PNG REQUIRED IMPORTED_TARGET libpng)
grasplab_add_test(sim_perception_tests
  SOURCES
    camera_test.cpp
    renderer_test.cpp
    depth_sensor_test.cpp
    point_cloud_builder_test.cpp
    segmentation_test.cpp
    jpeg_test.cpp
    mesh_import_test.cpp
  LIBS grasplab_sim_perception PkgConfig::PERCEPTION_TEST_PNG)
