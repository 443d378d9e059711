# learning: registration, merge metrics, C4.5 merge classifier, graph model
# construction, recognition, grasp learning, geometric baseline, reports.
add_library(grasplab_learning STATIC
  src/placeholder.cpp
)
target_include_directories(grasplab_learning PUBLIC include)
target_link_libraries(grasplab_learning
  PUBLIC grasplab_core grasplab_storage Eigen3::Eigen
  PRIVATE grasplab_pcl nlohmann_json::nlohmann_json)
