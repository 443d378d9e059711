// The PR2's kinematics: torso, head pan/tilt and two 7-DOF arms, with the
// joint origins, axes and limits of the PR2 URDF (pr2_description). Pure
// math, no physics: forward kinematics of every link we draw or attach
// cameras to, and inverse kinematics for a commanded gripper pose.
//
// Frames: every transform returned here maps link coordinates into
// base_link (x forward, y left, z up, origin on the floor under the base
// centre). The gripper "tool frame" is the PR2's <side>_gripper_tool_frame:
// origin between the fingertips, x = approach direction (out of the palm),
// y = closing direction (the fingers move along ±y), z = x × y.
#pragma once

#include <array>
#include <string_view>

#include <Eigen/Geometry>

namespace grasplab::sim {

enum class Arm { kLeft = 0, kRight = 1 };
inline constexpr std::string_view arm_name(Arm a) { return a == Arm::kLeft ? "left" : "right"; }

inline constexpr int kArmJoints = 7;
using ArmJoints = std::array<double, kArmJoints>;  // radians, URDF order below

// Arm joint order: shoulder_pan, shoulder_lift, upper_arm_roll, elbow_flex,
// forearm_roll, wrist_flex, wrist_roll. forearm_roll and wrist_roll are
// continuous (no limits).
struct JointLimit {
  double lower = 0;     // rad (or m for prismatic)
  double upper = 0;
  double velocity = 0;  // rad/s (m/s)
  bool continuous = false;
};

struct ArmLimits {
  std::array<JointLimit, kArmJoints> joint;
};
const ArmLimits& arm_limits(Arm arm);

// Torso lift: prismatic along z, 0 .. 0.33 m (URDF), 0.013 m/s.
inline constexpr JointLimit kTorsoLimit{0.0, 0.33, 0.013, false};
// Head pan (about z) and tilt (about y; positive tilts the head down).
inline constexpr JointLimit kHeadPanLimit{-3.007, 3.007, 6.0, false};
inline constexpr JointLimit kHeadTiltLimit{-0.471238, 1.39626, 5.0, false};
// Parallel gripper opening between the finger pads: 0 .. 0.09 m.
inline constexpr double kGripperMaxOpening = 0.09;

// Link frames of one arm, in base_link, for drawing and camera placement.
struct ArmLinkFrames {
  Eigen::Isometry3d shoulder_pan;    // <side>_shoulder_pan_link
  Eigen::Isometry3d upper_arm;       // <side>_upper_arm_link (at shoulder lift)
  Eigen::Isometry3d elbow;           // <side>_elbow_flex_link
  Eigen::Isometry3d forearm;         // <side>_forearm_roll_link
  Eigen::Isometry3d wrist;           // <side>_wrist_roll_link (= palm link)
  Eigen::Isometry3d tool;            // <side>_gripper_tool_frame
  Eigen::Isometry3d forearm_camera;  // <side>_forearm_cam_optical_frame
};

class Pr2Kinematics {
 public:
  explicit Pr2Kinematics(double torso_lift = 0.30);

  double torso_lift() const { return torso_; }
  void set_torso_lift(double metres);  // clamped to kTorsoLimit

  // Forward kinematics of the arm's tool frame in base_link.
  Eigen::Isometry3d tool_pose(Arm arm, const ArmJoints& q) const;
  ArmLinkFrames arm_frames(Arm arm, const ArmJoints& q) const;

  // Head: the tilt link and the head Kinect's optical frame (x right,
  // y down, z forward) in base_link.
  Eigen::Isometry3d head_tilt_link(double pan, double tilt) const;
  Eigen::Isometry3d head_camera_optical(double pan, double tilt) const;

  // 6×7 geometric Jacobian of the tool frame (rows: linear, angular; in
  // base_link).
  Eigen::Matrix<double, 6, kArmJoints> jacobian(Arm arm, const ArmJoints& q) const;

  // A comfortable pose with the gripper in front of the robot, above the table.
  static ArmJoints ready_pose(Arm arm);

 private:
  double torso_;
};

// Inverse kinematics result. `joints` is always within limits; when the
// target is unreachable it is the configuration whose tool pose is the
// closest found (weighted position + orientation error).
struct IkResult {
  ArmJoints joints{};
  bool reachable = false;          // within the tolerances below
  double position_error = 0;       // m, between target and reached tool origin
  double orientation_error = 0;    // rad, angle of the residual rotation
  Eigen::Isometry3d reached;       // tool pose actually reached, base_link
};

struct IkOptions {
  double position_tolerance = 0.002;    // m
  double orientation_tolerance = 0.035; // rad (2°)
  int max_iterations = 150;             // per start
  int restarts = 6;                     // extra seeded starts after the seed
  double orientation_weight = 0.3;      // m per rad when ranking poses
};

// Solves for the arm's joints placing the tool frame at `target` (base_link),
// starting from `seed` (normally the current joints), then from fixed
// spread-out starts. Deterministic.
IkResult solve_ik(const Pr2Kinematics& kin, Arm arm, const Eigen::Isometry3d& target,
                  const ArmJoints& seed, const IkOptions& options = {});

}  // namespace grasplab::sim
