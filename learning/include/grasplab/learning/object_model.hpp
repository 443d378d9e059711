// Object models and demonstrated grasps.
//
// Frames: a View's cloud and grasps are in base_link at the time the view
// was taken. A model's frame is the frame of the base cloud of its first
// merge, i.e. base_link of one member view ("model frame"); every member
// view v has view_to_model[v] mapping its coordinates into the model frame,
// and a grasp demonstrated in view v is stored as view_to_model[v] * grasp.
//
// Gripper tool frame convention (grasps, baseline planner): origin between
// the fingertips, x = approach direction (towards the object), y = closing
// direction (finger to finger), z = x cross y.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/learning/registration.hpp"

namespace grasplab::learning {

struct ModelGrasp {
  Eigen::Isometry3d pose_in_model = Eigen::Isometry3d::Identity();  // tool frame in model frame
  int attempts = 0;
  int successes = 0;
  std::int64_t source_view = -1;      // view it was demonstrated in, -1 if none
  std::vector<std::uint8_t> history;  // recent outcomes (1 success) when a window is used
  // successes / attempts; 0 before any attempt
  double probability() const {
    return attempts > 0 ? static_cast<double>(successes) / attempts : 0.0;
  }
};

// One segmented demonstration: cloud + label + grasp(s), all in base_link.
struct View {
  std::int64_t id = 0;
  std::string label;
  PointCloud cloud;
  std::vector<Eigen::Isometry3d> grasps;  // tool frame poses in base_link
};

struct ObjectModel {
  std::int64_t id = 0;
  std::string label;
  PointCloud cloud;  // model frame, voxel-downsampled union of its views
  std::vector<std::int64_t> member_views;
  std::vector<Eigen::Isometry3d> view_to_model;  // parallel to member_views
  std::vector<ModelGrasp> grasps;
  PreparedCloud prepared;  // features of `cloud` (valid after building)
};

}  // namespace grasplab::learning
