// Geometric baseline: grasps across the narrow dimension, nothing for
// objects wider than the gripper, tool frame convention.
#include "grasplab/learning/baseline_planner.hpp"

#include <gtest/gtest.h>

#include <random>

#include "grasplab/learning/synthetic.hpp"

namespace grasplab::learning {
namespace {

const SyntheticObject& named(const std::string& n) {
  static const auto objs = default_objects();
  for (const auto& o : objs)
    if (o.name == n) return o;
  return objs[0];
}

TEST(BaselinePlanner, TopGraspClosesAcrossTheNarrowSide) {
  std::mt19937_64 rng(2);
  ViewParams vp;
  vp.spacing = 0.005;
  const auto v = random_view(named("cereal_box"), vp, rng);  // 16 x 7 x 22 cm
  auto g = plan_geometric_grasps(v.cloud);
  ASSERT_TRUE(g.ok());
  ASSERT_FALSE(g->empty());
  const auto& best = g->front();
  EXPECT_EQ(best.kind, "top");
  EXPECT_NEAR(best.width, 0.07, 0.012);
  // closing direction is the box's 7 cm axis (object y) up to sign
  const Eigen::Vector3d box_y = v.object_to_base.linear().col(1);
  EXPECT_GT(std::abs(best.pose.linear().col(1).dot(box_y)), 0.95);
  // tool frame: x approach (down), right-handed, orthonormal
  EXPECT_NEAR(best.pose.linear().col(0).z(), -1.0, 1e-9);
  EXPECT_NEAR(best.pose.linear().determinant(), 1.0, 1e-9);
  EXPECT_LT(
      (best.pose.linear().transpose() * best.pose.linear() - Eigen::Matrix3d::Identity()).norm(),
      1e-9);
}

TEST(BaselinePlanner, SodaCanGetsGraspsWithinTheOpening) {
  std::mt19937_64 rng(4);
  const auto v = random_view(named("soda_can"), ViewParams{}, rng);
  auto g = plan_geometric_grasps(v.cloud);
  ASSERT_TRUE(g.ok());
  ASSERT_FALSE(g->empty());
  for (const auto& x : *g) {
    EXPECT_LE(x.width + 2 * 0.008, 0.09);
    EXPECT_GT(x.width, 0.03);  // a partial view of a 6.6 cm can
  }
}

TEST(BaselinePlanner, TooWideObjectsGetNoGrasp) {
  std::mt19937_64 rng(6);
  const auto v = random_view(named("bowl"), ViewParams{}, rng);  // 15 cm across
  auto g = plan_geometric_grasps(v.cloud);
  ASSERT_TRUE(g.ok());
  EXPECT_TRUE(g->empty());
}

TEST(BaselinePlanner, BadInput) {
  EXPECT_FALSE(plan_geometric_grasps(PointCloud{}).ok());
  PointCloud c;
  c.points.push_back({0, std::numeric_limits<float>::infinity(), 0, 0, 0, 0});
  EXPECT_FALSE(plan_geometric_grasps(c).ok());
}

}  // namespace
}  // namespace grasplab::learning
