#include "physics_world.hpp"

#include <gtest/gtest.h>

#include "grasplab/sim/object_catalog.hpp"

namespace grasplab::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d resting_at(double x, double y, double z, double yaw = 0) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(x, y, z);
  t.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return t;
}

// Tool frame pointing straight down (approach -z), closing along world y.
Eigen::Isometry3d top_down(const Eigen::Vector3d& p, double yaw = 0) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = p;
  t.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  return t;
}

struct GraspOutcome {
  double lift = 0;          // m the object's bottom rose above the table
  bool both_fingers = false;
  double squeeze = 0;       // N total normal force of both fingers at the end
};

// Settles the object, lowers an open gripper to `grasp` (tool frame), closes,
// lifts 0.15 m over 1 s and holds for 1 s.
GraspOutcome scripted_grasp(PhysicsWorld& w, int obj, const Eigen::Isometry3d& grasp,
                            Arm arm = Arm::kRight) {
  const TableGeometry table;
  for (int i = 0; i < 120; ++i) EXPECT_TRUE(w.step());
  Eigen::Isometry3d above = grasp;
  above.translation().z() += 0.12;
  w.place_gripper(arm, above, kGripperMaxOpening);
  // descend at 0.1 m/s
  for (int i = 0; i <= 288; ++i) {
    Eigen::Isometry3d t = grasp;
    t.translation().z() += 0.12 * (1.0 - std::min(1.0, i / 288.0));
    w.set_tool_pose(arm, t);
    EXPECT_TRUE(w.step());
  }
  w.command_opening(arm, 0.0);
  for (int i = 0; i < 240; ++i) EXPECT_TRUE(w.step());
  for (int i = 0; i <= 240; ++i) {
    Eigen::Isometry3d t = grasp;
    t.translation().z() += 0.15 * i / 240.0;
    w.set_tool_pose(arm, t);
    EXPECT_TRUE(w.step());
  }
  for (int i = 0; i < 240; ++i) EXPECT_TRUE(w.step());
  const ObjectObservation& o = w.observation(obj);
  const int a = static_cast<int>(arm);
  GraspOutcome out;
  out.lift = o.bottom_z - table.top_z;
  out.both_fingers = o.finger_contact[a][0] && o.finger_contact[a][1];
  out.squeeze = o.finger_force[a][0] + o.finger_force[a][1];
  return out;
}

TEST(PhysicsWorld, ObjectsRestOnTheTable) {
  TableGeometry table;
  PhysicsWorld w(table, {});
  int i = 0;
  for (const ObjectSpec& spec : default_objects()) {
    // two rows of five, 0.25 m apart: no two objects overlap
    w.add_object(spec, resting_at(0.47 + 0.25 * (i / 5), -0.4 + 0.2 * (i % 5), table.top_z + 0.002));
    ++i;
  }
  for (int s = 0; s < 480; ++s) ASSERT_TRUE(w.step()) << w.fault();
  for (int k = 0; k < w.object_count(); ++k) {
    const ObjectObservation& o = w.observation(k);
    EXPECT_NEAR(o.bottom_z, table.top_z, 0.006) << w.object_spec(k).name;
    EXPECT_TRUE(o.touches_table) << w.object_spec(k).name;
    EXPECT_LT(o.linear_velocity.norm(), 0.02) << w.object_spec(k).name;
  }
}

TEST(PhysicsWorld, TopDownGraspLiftsTheBall) {
  TableGeometry table;
  PhysicsWorld w(table, {});
  const int ball = w.add_object(generated_object("ball").value(), resting_at(0.6, -0.2, table.top_z));
  const GraspOutcome g = scripted_grasp(w, ball, top_down({0.6, -0.2, table.top_z + 0.03}));
  EXPECT_TRUE(g.both_fingers);
  EXPECT_GT(g.lift, 0.1);
  EXPECT_GT(g.squeeze, 20.0);  // the force limit presses, 40 N per finger
}

TEST(PhysicsWorld, ClosingOnAirHoldsNothing) {
  TableGeometry table;
  PhysicsWorld w(table, {});
  const int ball = w.add_object(generated_object("ball").value(), resting_at(0.6, -0.2, table.top_z));
  const GraspOutcome g = scripted_grasp(w, ball, top_down({0.6, 0.0, table.top_z + 0.03}));
  EXPECT_FALSE(g.both_fingers);
  EXPECT_LT(g.lift, 0.01);
  EXPECT_LT(w.gripper(Arm::kRight).opening, 0.005);  // fully closed
}

TEST(PhysicsWorld, SideGraspLiftsTheCupByItsRim) {
  TableGeometry table;
  PhysicsWorld w(table, {});
  const int cup = w.add_object(generated_object("cup").value(), resting_at(0.6, -0.2, table.top_z));
  // top-down over the rim wall at -y, fingers straddling the wall (closing along x)
  const GraspOutcome g =
      scripted_grasp(w, cup, top_down({0.6, -0.2 - 0.038, table.top_z + 0.085}, kPi / 2));
  EXPECT_TRUE(g.both_fingers);
  EXPECT_GT(g.lift, 0.1);
}

TEST(PhysicsWorld, PadPressureShowsWhereTheObjectTouches) {
  TableGeometry table;
  PhysicsWorld w(table, {});
  const int ball = w.add_object(generated_object("ball").value(), resting_at(0.6, -0.2, table.top_z));
  scripted_grasp(w, ball, top_down({0.6, -0.2, table.top_z + 0.03}));
  const GripperState& g = w.gripper(Arm::kRight);
  float total = 0;
  for (int f = 0; f < 2; ++f)
    for (float c : g.pads[f]) total += c;
  EXPECT_GT(total, 10.f);
  EXPECT_GT(g.pad_force[0], 5.0);
  EXPECT_GT(g.pad_force[1], 5.0);
}

}  // namespace
}  // namespace grasplab::sim
