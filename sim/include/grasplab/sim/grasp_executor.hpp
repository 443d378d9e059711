// Executes a grasp the way a careful operator would: move the open gripper
// to a pre-grasp pose backed off along the approach axis, approach, close,
// lift, and judge success from the simulator's pickup events. Used by the
// `grasplab sim grasp` command, the learning core's grasp trials (through
// the server's wiring) and tests.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "grasplab/sim/environment.hpp"

namespace grasplab::sim {

struct GraspPlan {
  Arm arm = Arm::kRight;
  Eigen::Isometry3d grasp = Eigen::Isometry3d::Identity();  // tool frame at closing, base_link
  double approach_distance = 0.10;  // m backed off along -x of the tool frame
  double lift_height = 0.15;        // m straight up after closing
  double hold_seconds = 1.0;        // s held at the top before judging
};

struct GraspTrial {
  bool reachable = false;         // pre-grasp and grasp poses reachable by IK
  bool succeeded = false;         // a pickup_succeeded event, still held after the hold
  bool held_at_end = false;
  std::string object;             // object picked, if any
  std::vector<SimEvent> events;   // everything the environment reported
  std::string detail;             // why it failed, in words
};

GraspTrial execute_grasp(Environment& env, const GraspPlan& plan);

// A plain geometric grasp from ground truth, for scripted checks: a
// top-down grasp over the object's centre, closing across its narrower
// horizontal side, at a height within the fingers' reach. `offset` shifts
// the grasp point along the object's long horizontal axis (m).
Result<GraspPlan> top_down_grasp_for(const Environment& env, std::string_view object,
                                     double offset = 0.0);

}  // namespace grasplab::sim
