#include "grasplab/sim/pr2_kinematics.hpp"

#include <algorithm>
#include <cmath>

namespace grasplab::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Joint origins from the PR2 URDF (pr2_description), metres.
const Eigen::Vector3d kTorsoOrigin(-0.05, 0.0, 0.739675);    // base -> torso_lift_link at lift 0
const Eigen::Vector3d kHeadPanOrigin(-0.01707, 0.0, 0.38145);  // torso -> head_pan_link
const Eigen::Vector3d kHeadTiltOrigin(0.068, 0.0, 0.0);       // head_pan -> head_tilt_link
// The head Kinect is mounted on top of the head, above the head plate
// (head_plate_frame is 0.0232, 0, 0.0645 from the tilt link), as on the
// PR2 of the paper's study; the optical centre in head_tilt_link:
const Eigen::Vector3d kKinectOrigin(0.05, 0.0, 0.20);
constexpr double kShoulderY = 0.188;                          // torso -> shoulder_pan
constexpr double kShoulderLiftX = 0.1;                        // pan -> lift
constexpr double kUpperArm = 0.4;                             // upper_arm -> elbow
constexpr double kForearm = 0.321;                            // forearm -> wrist
constexpr double kTool = 0.18;                                // palm -> tool frame
const Eigen::Vector3d kForearmCamOrigin(0.135, 0.0, 0.044);   // in forearm_roll_link

Eigen::Isometry3d translation(const Eigen::Vector3d& t) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.translation() = t;
  return m;
}
Eigen::Isometry3d rotation(const Eigen::Vector3d& axis, double angle) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  return m;
}
// URDF rpy: R = Rz(yaw) * Ry(pitch) * Rx(roll).
Eigen::Matrix3d rpy(double r, double p, double y) {
  return (Eigen::AngleAxisd(y, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(p, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(r, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}
// Optical frame (x right, y down, z forward) in a ROS body frame (x forward,
// y left, z up): the URDF's rpy(-pi/2, 0, -pi/2).
Eigen::Matrix3d optical_rotation() { return rpy(-kPi / 2, 0, -kPi / 2); }

ArmLimits make_limits(Arm arm) {
  ArmLimits l;
  if (arm == Arm::kRight) {
    l.joint[0] = {-2.2853981633974483, 0.7146018366025517, 2.088, false};
    l.joint[2] = {-3.9, 0.8, 3.27, false};
  } else {
    l.joint[0] = {-0.7146018366025517, 2.2853981633974483, 2.088, false};
    l.joint[2] = {-0.8, 3.9, 3.27, false};
  }
  l.joint[1] = {-0.5236, 1.3963, 2.082, false};
  l.joint[3] = {-2.3213, 0.0, 3.3, false};
  l.joint[4] = {-kPi, kPi, 3.6, true};
  l.joint[5] = {-2.18, 0.0, 3.078, false};
  l.joint[6] = {-kPi, kPi, 3.6, true};
  return l;
}

double wrap_angle(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

void clamp_to_limits(const ArmLimits& lim, ArmJoints& q) {
  for (int i = 0; i < kArmJoints; ++i) {
    const JointLimit& j = lim.joint[i];
    q[i] = j.continuous ? wrap_angle(q[i]) : std::clamp(q[i], j.lower, j.upper);
  }
}

// Chain of joint frames for one arm; frames[i] is the frame of joint i after
// its rotation, frames[7] the tool. Also returns the joint axes in base.
struct Chain {
  std::array<Eigen::Isometry3d, kArmJoints + 1> after;   // after joint i's motion
  std::array<Eigen::Vector3d, kArmJoints> axis;          // joint axis in base
  std::array<Eigen::Vector3d, kArmJoints> origin;        // joint origin in base
};

Chain chain(double torso, Arm arm, const ArmJoints& q) {
  const double side = arm == Arm::kLeft ? 1.0 : -1.0;
  const Eigen::Vector3d ux = Eigen::Vector3d::UnitX(), uy = Eigen::Vector3d::UnitY(),
                        uz = Eigen::Vector3d::UnitZ();
  // Parent offsets and axes of the seven joints, from the URDF.
  const std::array<Eigen::Vector3d, kArmJoints> offset = {
      Eigen::Vector3d(0, side * kShoulderY, 0), Eigen::Vector3d(kShoulderLiftX, 0, 0),
      Eigen::Vector3d::Zero(), Eigen::Vector3d(kUpperArm, 0, 0), Eigen::Vector3d::Zero(),
      Eigen::Vector3d(kForearm, 0, 0), Eigen::Vector3d::Zero()};
  const std::array<Eigen::Vector3d, kArmJoints> axes = {uz, uy, ux, uy, ux, uy, ux};
  Chain c;
  Eigen::Isometry3d t = translation(kTorsoOrigin + Eigen::Vector3d(0, 0, torso));
  for (int i = 0; i < kArmJoints; ++i) {
    t = t * translation(offset[i]);
    c.origin[i] = t.translation();
    c.axis[i] = t.linear() * axes[i];
    t = t * rotation(axes[i], q[i]);
    c.after[i] = t;
  }
  c.after[kArmJoints] = t * translation(Eigen::Vector3d(kTool, 0, 0));
  return c;
}

double rotation_angle(const Eigen::Matrix3d& r) {
  return Eigen::AngleAxisd(r).angle();
}

}  // namespace

const ArmLimits& arm_limits(Arm arm) {
  static const ArmLimits left = make_limits(Arm::kLeft);
  static const ArmLimits right = make_limits(Arm::kRight);
  return arm == Arm::kLeft ? left : right;
}

Pr2Kinematics::Pr2Kinematics(double torso_lift) { set_torso_lift(torso_lift); }

void Pr2Kinematics::set_torso_lift(double metres) {
  torso_ = std::clamp(metres, kTorsoLimit.lower, kTorsoLimit.upper);
}

Eigen::Isometry3d Pr2Kinematics::tool_pose(Arm arm, const ArmJoints& q) const {
  return chain(torso_, arm, q).after[kArmJoints];
}

ArmLinkFrames Pr2Kinematics::arm_frames(Arm arm, const ArmJoints& q) const {
  const Chain c = chain(torso_, arm, q);
  ArmLinkFrames f;
  f.shoulder_pan = c.after[0];
  f.upper_arm = c.after[2];
  f.elbow = c.after[3];
  f.forearm = c.after[4];
  f.wrist = c.after[6];
  f.tool = c.after[kArmJoints];
  // forearm camera: rpy(±pi/2, -0.5629, 0) on the forearm roll link, then
  // the optical rotation.
  const double roll = arm == Arm::kLeft ? -kPi / 2 : kPi / 2;
  Eigen::Isometry3d cam = c.after[4] * translation(kForearmCamOrigin);
  cam.linear() = cam.linear() * rpy(roll, -0.5628686837681712, 0) * optical_rotation();
  f.forearm_camera = cam;
  return f;
}

Eigen::Isometry3d Pr2Kinematics::head_tilt_link(double pan, double tilt) const {
  pan = std::clamp(pan, kHeadPanLimit.lower, kHeadPanLimit.upper);
  tilt = std::clamp(tilt, kHeadTiltLimit.lower, kHeadTiltLimit.upper);
  return translation(kTorsoOrigin + Eigen::Vector3d(0, 0, torso_)) * translation(kHeadPanOrigin) *
         rotation(Eigen::Vector3d::UnitZ(), pan) * translation(kHeadTiltOrigin) *
         rotation(Eigen::Vector3d::UnitY(), tilt);
}

Eigen::Isometry3d Pr2Kinematics::head_camera_optical(double pan, double tilt) const {
  Eigen::Isometry3d cam = head_tilt_link(pan, tilt) * translation(kKinectOrigin);
  cam.linear() = cam.linear() * optical_rotation();
  return cam;
}

Eigen::Matrix<double, 6, kArmJoints> Pr2Kinematics::jacobian(Arm arm, const ArmJoints& q) const {
  const Chain c = chain(torso_, arm, q);
  const Eigen::Vector3d p = c.after[kArmJoints].translation();
  Eigen::Matrix<double, 6, kArmJoints> j;
  for (int i = 0; i < kArmJoints; ++i) {
    j.block<3, 1>(0, i) = c.axis[i].cross(p - c.origin[i]);
    j.block<3, 1>(3, i) = c.axis[i];
  }
  return j;
}

ArmJoints Pr2Kinematics::ready_pose(Arm arm) {
  // Arms raised out to the sides, grippers beside the head: out of the head
  // camera's view of the table, clear of the objects.
  const double s = arm == Arm::kLeft ? 1.0 : -1.0;
  return {s * 1.2, -0.2, 0.0, -1.9, 0.0, -1.0, 0.0};
}

IkResult solve_ik(const Pr2Kinematics& kin, Arm arm, const Eigen::Isometry3d& target,
                  const ArmJoints& seed, const IkOptions& opt) {
  const ArmLimits& lim = arm_limits(arm);
  const double s = arm == Arm::kLeft ? 1.0 : -1.0;
  // Starts: the seed, then configurations spread over the workspace.
  std::vector<ArmJoints> starts = {seed};
  const std::array<ArmJoints, 8> spread = {{
      {s * 0.3, 0.5, s * 0.0, -1.6, 0.0, -0.6, 0.0},
      {s * 0.0, 0.3, s * -1.5, -1.2, 1.5, -1.0, 0.0},
      {s * 0.5, 0.8, s * 0.0, -1.0, 0.0, -1.2, 0.0},
      {s * -0.3, 0.2, s * 0.5, -0.5, -1.0, -0.5, 1.0},
      {s * 0.2, 1.0, s * -1.0, -2.0, 2.0, -1.5, -1.0},
      {s * -0.6, 0.6, s * 0.3, -1.4, 0.5, -0.3, 0.5},
      {s * 0.8, 0.4, s * -2.0, -0.8, -2.0, -1.8, 2.0},
      {s * 0.1, -0.2, s * 0.2, -0.3, 0.0, -0.8, 0.0},
  }};
  for (int i = 0; i < opt.restarts && i < static_cast<int>(spread.size()); ++i)
    starts.push_back(spread[i]);

  IkResult best;
  double best_cost = std::numeric_limits<double>::infinity();
  const Eigen::Matrix3d target_r = target.linear();
  for (ArmJoints q : starts) {
    clamp_to_limits(lim, q);
    for (int it = 0; it < opt.max_iterations; ++it) {
      const Eigen::Isometry3d reached = kin.tool_pose(arm, q);
      Eigen::Matrix<double, 6, 1> err;
      err.head<3>() = target.translation() - reached.translation();
      const Eigen::AngleAxisd aa(target_r * reached.linear().transpose());
      err.tail<3>() = aa.axis() * aa.angle();
      if (err.head<3>().norm() < opt.position_tolerance * 0.25 &&
          aa.angle() < opt.orientation_tolerance * 0.25)
        break;
      // Damped least squares step; damping grows near singularities.
      const Eigen::Matrix<double, 6, kArmJoints> j = kin.jacobian(arm, q);
      const double lambda = 0.02 + 0.1 * std::min(1.0, err.head<3>().norm());
      const Eigen::Matrix<double, 6, 6> jjt =
          j * j.transpose() + lambda * lambda * Eigen::Matrix<double, 6, 6>::Identity();
      Eigen::Matrix<double, kArmJoints, 1> dq = j.transpose() * jjt.ldlt().solve(err);
      // limit the step so the linearisation stays valid
      const double max_step = 0.3;
      const double n = dq.cwiseAbs().maxCoeff();
      if (n > max_step) dq *= max_step / n;
      for (int k = 0; k < kArmJoints; ++k) q[k] += dq[k];
      clamp_to_limits(lim, q);
    }
    const Eigen::Isometry3d reached = kin.tool_pose(arm, q);
    const double pe = (target.translation() - reached.translation()).norm();
    const double oe = rotation_angle(target_r * reached.linear().transpose());
    const double cost = pe + opt.orientation_weight * oe;
    if (cost < best_cost) {
      best_cost = cost;
      best.joints = q;
      best.position_error = pe;
      best.orientation_error = oe;
      best.reached = reached;
      best.reachable = pe <= opt.position_tolerance && oe <= opt.orientation_tolerance;
    }
    if (best.reachable) break;
  }
  return best;
}

}  // namespace grasplab::sim
