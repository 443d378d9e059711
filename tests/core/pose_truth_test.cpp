// The strict ground-truth pose test (core/pose_truth.hpp) on hand-made
// poses: what counts as the same pose for each declared symmetry.
#include "grasplab/core/pose_truth.hpp"

#include <gtest/gtest.h>

namespace grasplab {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d pose(double x, double y, double z, double yaw) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

// a turn of the object about its own vertical axis through `axis` (object frame)
Eigen::Isometry3d turned(const Eigen::Isometry3d& p, double yaw, const Eigen::Vector3d& axis) {
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  g.translation() = axis - g.linear() * axis;
  return p * g;
}

const ObjectSymmetry kNone{};
const ObjectSymmetry kCan{SymmetryKind::kVertical, {0, 0, 0}};
const ObjectSymmetry kBox{SymmetryKind::kHalfTurn, {0, 0, 0}};
const ObjectSymmetry kBall{SymmetryKind::kFull, {0, 0, 0.03}};
const Eigen::Vector3d kRef(0.02, -0.01, 0.03);  // a point of the observed part, object frame

TEST(PoseTruth, TheTrueOrNearlyTruePoseIsRightForEverySymmetry) {
  const Eigen::Isometry3d truth = pose(0.6, 0.1, 0.7, 0.4);
  for (const ObjectSymmetry& s : {kNone, kCan, kBox, kBall}) {
    EXPECT_TRUE(pose_error(truth, truth, s, kRef).within({})) << describe(s);
    const PoseError e = pose_error(pose(0.605, 0.1, 0.7, 0.4 + 0.1), truth, s, kRef);
    EXPECT_TRUE(e.within({})) << describe(s) << " " << e.translation << " " << e.rotation;
  }
}

TEST(PoseTruth, AHalfTurnIsWrongForAnObjectWithoutSymmetryAndRightForABox) {
  const Eigen::Isometry3d truth = pose(0.6, 0.1, 0.7, 0.4);
  const Eigen::Isometry3d flipped = turned(truth, kPi, Eigen::Vector3d::Zero());
  const PoseError truck = pose_error(flipped, truth, kNone, kRef);
  EXPECT_FALSE(truck.within({}));
  EXPECT_NEAR(truck.rotation, kPi, 1e-9);
  EXPECT_TRUE(pose_error(flipped, truth, kBox, kRef).within({}));
  // a quarter turn is wrong even for the box
  EXPECT_FALSE(
      pose_error(turned(truth, kPi / 2, Eigen::Vector3d::Zero()), truth, kBox, kRef).within({}));
}

TEST(PoseTruth, ACanTurnedAboutItsAxisIsRightButTurnedAboutAnotherAxisIsNot) {
  const Eigen::Isometry3d truth = pose(0.6, 0.1, 0.7, -1.0);
  for (double yaw : {0.3, 1.7, -2.9})
    EXPECT_TRUE(
        pose_error(turned(truth, yaw, Eigen::Vector3d::Zero()), truth, kCan, kRef).within({}))
        << yaw;
  // about a vertical 5 cm off the axis the can moves away: wrong
  const PoseError off =
      pose_error(turned(truth, 1.0, Eigen::Vector3d(0.05, 0, 0)), truth, kCan, kRef);
  EXPECT_FALSE(off.within({}));
  EXPECT_GT(off.translation, 0.04);
  // tipped over by 30 degrees: wrong whatever the turn
  Eigen::Isometry3d tipped = truth;
  tipped.linear() = truth.linear() * Eigen::AngleAxisd(0.52, Eigen::Vector3d::UnitX()).matrix();
  EXPECT_FALSE(pose_error(tipped, truth, kCan, kRef).within({}));
}

TEST(PoseTruth, APlainBallMayTurnAnyWayAboutItsCentreAStripedOneMayNot) {
  const Eigen::Isometry3d truth = pose(0.7, -0.1, 0.7, 0.2);
  Eigen::Isometry3d rolled = Eigen::Isometry3d::Identity();
  rolled.linear() = Eigen::AngleAxisd(1.3, Eigen::Vector3d(1, 2, 0.5).normalized()).matrix();
  const Eigen::Vector3d c = to_eigen(kBall.centre);
  rolled.translation() = c - rolled.linear() * c;
  const Eigen::Isometry3d estimate = truth * rolled;
  EXPECT_TRUE(pose_error(estimate, truth, kBall, kRef).within({}));
  EXPECT_FALSE(pose_error(estimate, truth, kNone, kRef).within({}));  // the striped ball
  // displaced by 2 cm: wrong for both
  Eigen::Isometry3d moved = estimate;
  moved.translation() += Eigen::Vector3d(0.02, 0, 0);
  EXPECT_FALSE(pose_error(moved, truth, kBall, kRef).within({}));
}

TEST(PoseTruth, ASlideIsMeasuredAtTheObservedPart) {
  const Eigen::Isometry3d truth = pose(0.6, 0.0, 0.7, 0.0);
  Eigen::Isometry3d slid = truth;
  slid.translation() += Eigen::Vector3d(0.013, 0, 0);
  const PoseError e = pose_error(slid, truth, kBox, kRef);
  EXPECT_NEAR(e.translation, 0.013, 1e-9);
  EXPECT_FALSE(e.within({}));
  EXPECT_TRUE(e.within({0.015, 0.1745}));
}

TEST(PoseTruth, PairFormJudgesTheObjectPoseARegistrationImplies) {
  // the same object in two views; the true registration maps target onto base
  const Eigen::Isometry3d base_object = pose(0.6, 0.1, 0.7, 0.3);
  const Eigen::Isometry3d target_object = pose(0.7, -0.2, 0.7, 2.0);
  const Eigen::Isometry3d truth = base_object * target_object.inverse();
  const Eigen::Vector3d centroid = target_object * kRef;
  EXPECT_TRUE(pair_pose_error(truth, base_object, target_object, kNone, centroid).within({}));
  // the registration that turns the target end for end onto the base
  const Eigen::Isometry3d flip =
      turned(base_object, kPi, Eigen::Vector3d::Zero()) * target_object.inverse();
  EXPECT_FALSE(pair_pose_error(flip, base_object, target_object, kNone, centroid).within({}));
  EXPECT_TRUE(pair_pose_error(flip, base_object, target_object, kBox, centroid).within({}));
}

TEST(PoseTruth, SymmetryKindsReadAndWriteTheirNames) {
  for (SymmetryKind k :
       {SymmetryKind::kNone, SymmetryKind::kVertical, SymmetryKind::kHalfTurn, SymmetryKind::kFull})
    EXPECT_EQ(parse_symmetry_kind(to_string(k)), k);
  EXPECT_FALSE(parse_symmetry_kind("cylindrical").has_value());
}

}  // namespace
}  // namespace grasplab
