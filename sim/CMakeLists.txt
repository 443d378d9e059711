# sim: the simulated lab. Bullet world, PR2 kinematics and control, objects,
# events, scene state. Perception (rendering, cameras, depth noise, point
# clouds, segmentation, JPEG, mesh import) is the sub-library in perception/
# so that OSMesa and PCL headers stay in few translation units.
add_subdirectory(perception)

add_library(grasplab_sim STATIC
  src/mesh_builder.cpp
  src/object_catalog.cpp
  src/environment.cpp
  src/grasp_executor.cpp
  src/physics_world.cpp
  src/pr2_kinematics.cpp
  src/resting_poses.cpp
  src/table.cpp
)
target_include_directories(grasplab_sim PUBLIC include PRIVATE src)
target_link_libraries(grasplab_sim
  PUBLIC grasplab_core grasplab_sim_perception Eigen3::Eigen
  PRIVATE PkgConfig::BULLET nlohmann_json::nlohmann_json)
