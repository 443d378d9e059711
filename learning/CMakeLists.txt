# learning: registration, merge metrics, C4.5 merge classifier, graph model
# construction, recognition, grasp learning, geometric baseline, reports.
# Only kd_index.cpp includes PCL headers; public headers use core + Eigen.
add_library(grasplab_learning STATIC
  src/kd_index.cpp
  src/cloud_ops.cpp
  src/registration.cpp
  src/metrics.cpp
  src/synthetic.cpp
  src/decision_tree.cpp
  src/model_builder.cpp
  src/grasp_learning.cpp
  src/recognition.cpp
  src/baseline_planner.cpp
  src/evaluation.cpp
  src/dataset.cpp
)
target_include_directories(grasplab_learning PUBLIC include)
target_link_libraries(grasplab_learning
  PUBLIC grasplab_core grasplab_storage Eigen3::Eigen
  PRIVATE grasplab_pcl nlohmann_json::nlohmann_json)
