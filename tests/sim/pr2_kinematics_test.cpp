#include "grasplab/sim/pr2_kinematics.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <random>
#include <regex>
#include <sstream>

namespace grasplab::sim {
namespace {

constexpr double kTorso = 0.30;

TEST(Pr2Kinematics, ZeroPoseToolFrameIsArmLengthInFrontOfShoulder) {
  Pr2Kinematics kin(kTorso);
  const ArmJoints zero{};
  // shoulder pan at torso + (0, -0.188, 0); lift 0.1, upper arm 0.4,
  // forearm 0.321, tool 0.18 straight ahead along x.
  const Eigen::Vector3d tool = kin.tool_pose(Arm::kRight, zero).translation();
  EXPECT_NEAR(tool.x(), -0.05 + 0.1 + 0.4 + 0.321 + 0.18, 1e-9);
  EXPECT_NEAR(tool.y(), -0.188, 1e-9);
  EXPECT_NEAR(tool.z(), 0.739675 + kTorso, 1e-9);
  const Eigen::Vector3d left = kin.tool_pose(Arm::kLeft, zero).translation();
  EXPECT_NEAR(left.y(), 0.188, 1e-9);
}

TEST(Pr2Kinematics, ElbowFlexBendsTheForearmDownwards) {
  Pr2Kinematics kin(kTorso);
  ArmJoints q{};
  q[3] = -3.14159265 / 2;  // elbow flexed 90 degrees (negative = bend)
  const ArmLinkFrames f = kin.arm_frames(Arm::kRight, q);
  // URDF axis y: a negative rotation about y turns +x towards +z
  const Eigen::Vector3d forearm_dir = (f.wrist.translation() - f.elbow.translation()).normalized();
  EXPECT_NEAR(forearm_dir.z(), 1.0, 1e-6);
  EXPECT_NEAR((f.elbow.translation() - f.upper_arm.translation()).norm(), 0.4, 1e-9);
  EXPECT_NEAR((f.wrist.translation() - f.elbow.translation()).norm(), 0.321, 1e-9);
}

TEST(Pr2Kinematics, HeadCameraLooksForwardAndDownWhenTilted) {
  Pr2Kinematics kin(kTorso);
  const Eigen::Isometry3d cam = kin.head_camera_optical(0.0, 0.9);
  const Eigen::Vector3d forward = cam.linear().col(2);  // optical z
  EXPECT_GT(forward.x(), 0.5);
  EXPECT_LT(forward.z(), -0.5);
  EXPECT_NEAR(cam.linear().col(0).y(), -1.0, 1e-6);  // optical x points right (-y)
  EXPECT_GT(cam.translation().z(), 1.3);
}

TEST(Pr2Kinematics, JacobianMatchesFiniteDifferences) {
  Pr2Kinematics kin(kTorso);
  const ArmJoints q = {-0.3, 0.4, -0.5, -1.2, 0.7, -0.9, 0.3};
  const auto j = kin.jacobian(Arm::kRight, q);
  for (int i = 0; i < kArmJoints; ++i) {
    ArmJoints qp = q;
    qp[i] += 1e-6;
    const Eigen::Vector3d dp = (kin.tool_pose(Arm::kRight, qp).translation() -
                                kin.tool_pose(Arm::kRight, q).translation()) / 1e-6;
    EXPECT_NEAR((dp - j.block<3, 1>(0, i)).norm(), 0.0, 1e-4) << "joint " << i;
  }
}

// Random configurations within limits are reached again by IK from the
// ready pose within 2 mm and 2 degrees.
TEST(Pr2Kinematics, IkReachesReachablePoses) {
  Pr2Kinematics kin(kTorso);
  std::mt19937_64 rng(7);
  int solved = 0, total = 0;
  for (Arm arm : {Arm::kRight, Arm::kLeft}) {
    const ArmLimits& lim = arm_limits(arm);
    for (int trial = 0; trial < 40; ++trial) {
      ArmJoints q;
      for (int i = 0; i < kArmJoints; ++i) {
        const double lo = lim.joint[i].continuous ? -3.0 : lim.joint[i].lower;
        const double hi = lim.joint[i].continuous ? 3.0 : lim.joint[i].upper;
        q[i] = std::uniform_real_distribution<double>(lo + 0.05, hi - 0.05)(rng);
      }
      const Eigen::Isometry3d target = kin.tool_pose(arm, q);
      const IkResult r = solve_ik(kin, arm, target, Pr2Kinematics::ready_pose(arm));
      ++total;
      if (r.reachable) {
        ++solved;
        EXPECT_LE(r.position_error, 0.002);
        EXPECT_LE(r.orientation_error, 0.035);
        EXPECT_LE((kin.tool_pose(arm, r.joints).translation() - target.translation()).norm(), 0.002);
      }
      for (int i = 0; i < kArmJoints; ++i)
        if (!lim.joint[i].continuous) {
          EXPECT_GE(r.joints[i], lim.joint[i].lower - 1e-9);
          EXPECT_LE(r.joints[i], lim.joint[i].upper + 1e-9);
        }
    }
  }
  // every pose was produced by the arm itself, so nearly all must be solved
  EXPECT_GE(solved, total * 9 / 10) << solved << " of " << total;
}

TEST(Pr2Kinematics, IkOnTableTopGraspPoses) {
  Pr2Kinematics kin(kTorso);
  // top-down grasps (approach -z) over the near half of the table
  int reached = 0;
  for (double x : {0.45, 0.55, 0.65})
    for (double y : {-0.35, -0.2, 0.0}) {
      Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
      t.translation() = Eigen::Vector3d(x, y, 0.75);
      t.linear() = Eigen::AngleAxisd(3.14159265 / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
      const IkResult r = solve_ik(kin, Arm::kRight, t, Pr2Kinematics::ready_pose(Arm::kRight));
      reached += r.reachable;
    }
  EXPECT_GE(reached, 8);
}

TEST(Pr2Kinematics, UnreachableTargetEndsAtClosestPoseAndSaysSo) {
  Pr2Kinematics kin(kTorso);
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() = Eigen::Vector3d(2.5, -0.2, 1.0);  // 2.5 m ahead: beyond any reach
  const IkResult r = solve_ik(kin, Arm::kRight, far, Pr2Kinematics::ready_pose(Arm::kRight));
  EXPECT_FALSE(r.reachable);
  EXPECT_GT(r.position_error, 1.0);
  // the arm stretches towards it: the reached point is near full extension
  const Eigen::Vector3d shoulder(0.05, -0.188, 0.739675 + kTorso);
  EXPECT_GT((r.reached.translation() - shoulder).norm(), 0.85);
  EXPECT_NEAR(r.position_error, (r.reached.translation() - far.translation()).norm(), 1e-9);
}

// The joint origins used by the kinematics are the PR2 URDF's. When the
// shared assets are present, read them from pr2.urdf and compare.
TEST(Pr2Kinematics, JointOriginsMatchThePr2Urdf) {
  const std::string path =
      std::string(GRASPLAB_SOURCE_DIR) + "/../shared/assets/pr2/pr2_description/pr2.urdf";
  std::ifstream in(path);
  if (!in) GTEST_SKIP() << "PR2 description not found at " << path;
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string urdf = ss.str();
  auto origin_of = [&](const std::string& joint) {
    const std::regex re("<joint name=\"" + joint +
                        "\"[^>]*>[\\s\\S]*?<origin[^>]*xyz=\"([^\"]+)\"");
    std::smatch m;
    EXPECT_TRUE(std::regex_search(urdf, m, re)) << joint;
    std::istringstream v(m[1].str());
    Eigen::Vector3d o;
    v >> o.x() >> o.y() >> o.z();
    return o;
  };
  EXPECT_NEAR((origin_of("torso_lift_joint") - Eigen::Vector3d(-0.05, 0, 0.739675)).norm(), 0, 1e-6);
  EXPECT_NEAR((origin_of("r_shoulder_pan_joint") - Eigen::Vector3d(0, -0.188, 0)).norm(), 0, 1e-6);
  EXPECT_NEAR((origin_of("r_shoulder_lift_joint") - Eigen::Vector3d(0.1, 0, 0)).norm(), 0, 1e-6);
  EXPECT_NEAR((origin_of("r_elbow_flex_joint") - Eigen::Vector3d(0.4, 0, 0)).norm(), 0, 1e-6);
  EXPECT_NEAR((origin_of("r_wrist_flex_joint") - Eigen::Vector3d(0.321, 0, 0)).norm(), 0, 1e-6);
  EXPECT_NEAR((origin_of("r_gripper_tool_joint") - Eigen::Vector3d(0.18, 0, 0)).norm(), 0, 1e-6);
  EXPECT_NEAR((origin_of("head_pan_joint") - Eigen::Vector3d(-0.01707, 0, 0.38145)).norm(), 0, 1e-6);
}

}  // namespace
}  // namespace grasplab::sim
