add_subdirectory(perception)

grasplab_add_test(sim_tests
  SOURCES
    pr2_kinematics_test.cpp
    physics_world_test.cpp
    environment_test.cpp
    property_objects_test.cpp
    sensors_test.cpp
    resting_poses_test.cpp
  LIBS grasplab_sim nlohmann_json::nlohmann_json)
# physics_world.hpp is private to sim/; its tests reach it directly.
target_include_directories(sim_tests PRIVATE ${PROJECT_SOURCE_DIR}/sim/src)
