#include "grasplab/sim/grasp_executor.hpp"

#include <algorithm>
#include <cmath>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/object_catalog.hpp"

namespace grasplab::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Moves to `pose` and waits until the arm stops (bounded time).
bool move_to(Environment& env, Arm arm, const Eigen::Isometry3d& pose, GraspTrial& trial,
             double max_seconds = 4.0) {
  Result<ArmCommandReply> r = env.set_gripper_target(arm, to_pose(pose));
  if (!r) {
    trial.detail = r.error().to_string();
    return false;
  }
  // travel until the arm stops, then let the fingers settle
  for (double t = 0; t < max_seconds && env.gripper(arm).arm_moving; t += 0.05) env.step(0.05);
  env.step(0.2);
  return r->reachable;
}

void collect(Environment& env, GraspTrial& t) {
  for (SimEvent& e : env.take_events()) {
    if (e.type == SimEventType::kPickupSucceeded) {
      t.succeeded = true;
      t.object = e.object;
    }
    if (e.type == SimEventType::kObjectReleased) t.succeeded = false;
    t.events.push_back(std::move(e));
  }
}

}  // namespace

GraspTrial execute_grasp(Environment& env, const GraspPlan& plan) {
  GraspTrial trial;
  env.take_events();
  env.set_gripper_closed(plan.arm, false);
  env.step(0.4);
  Eigen::Isometry3d pre = plan.grasp;
  pre.translation() -= plan.grasp.linear().col(0) * plan.approach_distance;
  // turn to the grasp orientation high above the table first, so the
  // fingers do not sweep through the objects, then descend to the pre-grasp
  Eigen::Isometry3d high = pre;
  high.translation().z() = std::max(pre.translation().z(), env.config().table.top_z + 0.35);
  move_to(env, plan.arm, high, trial);
  const bool pre_ok = move_to(env, plan.arm, pre, trial);
  const bool grasp_ok = pre_ok && move_to(env, plan.arm, plan.grasp, trial);
  trial.reachable = pre_ok && grasp_ok;
  collect(env, trial);
  if (!trial.reachable) {
    if (trial.detail.empty()) trial.detail = "grasp pose not reachable";
    return trial;
  }
  env.set_gripper_closed(plan.arm, true);
  env.step(1.0);
  Eigen::Isometry3d up = plan.grasp;
  up.translation().z() += plan.lift_height;
  move_to(env, plan.arm, up, trial);
  env.step(plan.hold_seconds);
  collect(env, trial);
  const std::vector<ObjectState> objs = env.objects();
  for (const ObjectState& o : objs)
    if (o.held_by == static_cast<int>(plan.arm) && o.name == trial.object) trial.held_at_end = true;
  trial.succeeded = trial.succeeded && trial.held_at_end;
  if (!trial.succeeded && trial.detail.empty()) {
    trial.detail = "nothing held after lifting";
    for (const SimEvent& e : trial.events)
      if (e.type == SimEventType::kPickupFailed || e.type == SimEventType::kObjectReleased ||
          e.type == SimEventType::kObjectBroken || e.type == SimEventType::kPartDetached)
        trial.detail = std::string(to_string(e.type)) + (e.detail.empty() ? "" : ": " + e.detail);
  }
  return trial;
}

Result<GraspPlan> top_down_grasp_for(const Environment& env, std::string_view object,
                                     double offset) {
  Result<int> index = env.object_index(object);
  if (!index) return index.error();
  const ObjectState st = env.objects()[*index];
  const ObjectSpec* spec = nullptr;
  for (const ObjectSpec& s : env.config().objects)
    if (s.name == object) spec = &s;
  const ObjectExtent e = object_extent(*spec);
  const Eigen::Isometry3d pose = to_isometry(st.pose);
  // horizontal axes of the object in the world; close across the narrower
  const Eigen::Vector3d centre_obj(0.5 * (e.min.x + e.max.x), 0.5 * (e.min.y + e.max.y), 0);
  const double sx = e.max.x - e.min.x, sy = e.max.y - e.min.y;
  Eigen::Vector3d long_axis = pose.linear() * (sx >= sy ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY());
  long_axis.z() = 0;
  if (long_axis.norm() < 1e-6) long_axis = Eigen::Vector3d::UnitX();
  long_axis.normalize();
  const Eigen::Vector3d centre = pose * centre_obj + offset * long_axis;
  // world heights of the object's top and bottom
  double top = -1e9, bottom = 1e9;
  for (double x : {e.min.x, e.max.x})
    for (double y : {e.min.y, e.max.y})
      for (double z : {e.min.z, e.max.z}) {
        const double wz = (pose * Eigen::Vector3d(x, y, z)).z();
        top = std::max(top, wz);
        bottom = std::min(bottom, wz);
      }
  const double height = top - bottom;
  // grip 2 cm below the top, or mid-height on low objects
  const double grip_z = std::max(bottom + 0.5 * height, top - 0.02);
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.translation() = Eigen::Vector3d(centre.x(), centre.y(), grip_z);
  // tool x = down, tool y = closing = horizontal perpendicular to the long axis
  const Eigen::Vector3d x(0, 0, -1);
  const Eigen::Vector3d y = Eigen::Vector3d::UnitZ().cross(long_axis).normalized();
  g.linear().col(0) = x;
  g.linear().col(1) = y;
  g.linear().col(2) = x.cross(y);
  // Far objects are out of reach straight from above: tilt the approach
  // towards the robot (about the closing axis) until the arm reaches the
  // grasp and its pre-grasp; the nearer arm first.
  const Arm near_arm = centre.y() >= 0 ? Arm::kLeft : Arm::kRight;
  const Arm far_arm = near_arm == Arm::kLeft ? Arm::kRight : Arm::kLeft;
  GraspPlan plan;
  plan.arm = near_arm;
  plan.grasp = g;
  for (double tilt : {0.0, 0.3, 0.6, 0.9})
    for (Arm arm : {near_arm, far_arm}) {
      Eigen::Isometry3d t = g;
      // rotate about world axis perpendicular to the robot->object direction
      Eigen::Vector3d towards(centre.x(), centre.y(), 0);
      towards.normalize();
      const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ().cross(towards).normalized();
      t.linear() = Eigen::AngleAxisd(-tilt, axis).toRotationMatrix() * g.linear();
      Eigen::Isometry3d pre = t;
      pre.translation() -= t.linear().col(0) * plan.approach_distance;
      const ArmJoints seed = Pr2Kinematics::ready_pose(arm);
      const IkResult a = solve_ik(env.kinematics(), arm, t, seed);
      const IkResult b = solve_ik(env.kinematics(), arm, pre, a.joints);
      if (a.reachable && b.reachable) {
        plan.arm = arm;
        plan.grasp = t;
        return plan;
      }
    }
  (void)kPi;
  return plan;  // unreachable: execute_grasp reports it
}

}  // namespace grasplab::sim
