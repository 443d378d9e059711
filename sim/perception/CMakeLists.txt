# sim perception: OSMesa renderer, camera models, Kinect-like depth noise,
# depth -> point cloud, table-top segmentation (PCL), JPEG (TurboJPEG),
# mesh import (assimp; PNG textures via libpng).
# GL, PCL and assimp headers stay inside src/renderer.cpp,
# src/segmentation.cpp and src/mesh_import.cpp.
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)

add_library(grasplab_sim_perception STATIC
  src/camera.cpp
  src/depth_sensor.cpp
  src/jpeg.cpp
  src/mesh_import.cpp
  src/point_cloud_builder.cpp
  src/renderer.cpp
  src/segmentation.cpp
)
target_include_directories(grasplab_sim_perception PUBLIC include ../include)
target_link_libraries(grasplab_sim_perception
  PUBLIC grasplab_core Eigen3::Eigen
  PRIVATE PkgConfig::OSMESA PkgConfig::TURBOJPEG PkgConfig::ASSIMP PkgConfig::PNG grasplab_pcl
          nlohmann_json::nlohmann_json)
# Let our Assimp::aiAssertViolation (src/mesh_import.cpp) interpose the
# library's aborting one in every executable that links this library. The
# --undefined pulls mesh_import.o out of the archive even where nothing else
# asks for it, so the exported symbol always exists (mold warns otherwise).
target_link_options(grasplab_sim_perception INTERFACE
  "LINKER:--undefined=_ZN6Assimp17aiAssertViolationEPKcS1_i"
  "LINKER:--export-dynamic-symbol=_ZN6Assimp17aiAssertViolationEPKcS1_i")
