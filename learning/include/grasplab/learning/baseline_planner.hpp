// Geometric baseline grasp planner: grasps from the object's point cloud
// alone (the paper compared against the PR2's standard planner).
//
// Candidates: top-down grasps (approach -z) closing across the horizontal
// principal axes, and side grasps approaching horizontally from the robot's
// side (bearing from base_link's origin +-45 degrees) closing horizontally.
// Each candidate measures the object's width between the fingers (points
// in the finger band), needs width + 2 * finger_clearance <= max_opening,
// and is rejected when cloud points would be inside the palm (deeper than
// finger_length behind the fingertips' centre). Ranked by opening margin,
// top-down grasps slightly preferred.
//
// Poses are of the gripper tool frame in base_link: origin between the
// fingertips, x = approach direction, y = closing direction, z = x cross y.
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::learning {

struct BaselineParams {
  double max_opening = 0.09;        // m, PR2 gripper fully open
  double finger_clearance = 0.008;  // m, free space each side
  double finger_length = 0.05;      // m, fingertip to palm
  double finger_width = 0.02;       // m, pad width (along the third axis)
  double grasp_depth = 0.025;       // m, top grasps: fingertips this far below the top
  std::size_t max_grasps = 10;
};

struct BaselineGrasp {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // tool frame in base_link
  double width = 0;                                        // object width between the fingers (m)
  double score = 0;                                        // higher is better, [0, 1.1]
  std::string kind;                                        // "top" or "side"
};

// Errors: invalid cloud (empty, NaN, too large).
Result<std::vector<BaselineGrasp>> plan_geometric_grasps(const PointCloud& cloud,
                                                         const BaselineParams& params = {});

}  // namespace grasplab::learning
