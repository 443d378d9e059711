# sim perception: OSMesa renderer, camera models, Kinect-like depth noise,
# depth -> point cloud, table-top segmentation (PCL), JPEG (TurboJPEG),
# mesh import (assimp).
add_library(grasplab_sim_perception STATIC
  src/placeholder.cpp
)
target_include_directories(grasplab_sim_perception PUBLIC include ../include)
target_link_libraries(grasplab_sim_perception
  PUBLIC grasplab_core Eigen3::Eigen
  PRIVATE PkgConfig::OSMESA PkgConfig::TURBOJPEG PkgConfig::ASSIMP grasplab_pcl
          nlohmann_json::nlohmann_json)
