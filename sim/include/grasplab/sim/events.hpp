// Events the simulated lab reports to the study logic. Times are simulated
// seconds since the environment was created (or its state restored).
#pragma once

#include <string>
#include <string_view>

#include "grasplab/core/geometry.hpp"
#include "grasplab/sim/pr2_kinematics.hpp"

namespace grasplab::sim {

enum class SimEventType {
  kGripperClosed,    // a close command finished (fingers stopped)
  kGripperOpened,    // an open command finished
  kPickupSucceeded,  // object held by both fingers and its bottom >= 5 cm above the table
  kPickupFailed,     // after a close: lifted >= 5 cm, or reopened, without holding an object
  kObjectReleased,   // a picked-up object is no longer held (opened, or slipped: detail)
  kObjectAtRest,     // a released object came to rest: section 0..5, or -1 off the table
  kHeldBeyondTable,  // a held object's centre crossed beyond the table edge
  kHeldOverTable,    // ... and came back over the table
  kObjectBroken,     // a fragile part was squeezed beyond its crush force
  kPartDetached,     // a detachable part came off
  kSimulationReset,  // NaN / explosion detected; the scene was restored (detail says why)
};

std::string_view to_string(SimEventType t);

struct SimEvent {
  SimEventType type = SimEventType::kGripperClosed;
  double sim_time = 0;         // s
  Arm arm = Arm::kRight;       // the gripper involved (gripper and pickup events)
  std::string object;          // object name, empty if none
  int section = -1;            // kObjectAtRest: 0..5, -1 off the table
  Pose object_pose;            // object frame in base_link at the event
  double gripper_opening = 0;  // m, between the finger pads
  Pose tool_pose;              // the gripper's tool frame in base_link at the event
  // kPickupSucceeded: the tool frame in base_link when the close that took
  // the object finished (the grasp; tool_pose is then the lifted pose)
  Pose close_tool_pose;
  std::string detail;  // human-readable extra ("slipped", "nan in body cup")
};

}  // namespace grasplab::sim
