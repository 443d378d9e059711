// Each merge metric against hand-computed values on tiny clouds; the exact
// diameter against brute force.
#include "grasplab/learning/metrics.hpp"

#include <gtest/gtest.h>

#include <random>

namespace grasplab::learning {
namespace {

PointCloud cloud(std::initializer_list<ColoredPoint> pts) {
  PointCloud c;
  c.points = pts;
  return c;
}

// B: 4 points; T: 3 points; R = T shifted by +1 m in x (as if registered).
// Distances from B to R chosen by hand:
//   b0 (0,0,0)    -> r0 (0,0,0.003)      d = 0.003   (overlap, delta 5 mm)
//   b1 (0.1,0,0)  -> r1 (0.1,0.004,0)    d = 0.004   (overlap)
//   b2 (0.2,0,0)  -> r2 (0.2,0,0.02)     d = 0.02    (not overlapping)
//   b3 (0.5,0,0)  -> r2 (0.2,0,0.02)     d = sqrt(0.09 + 0.0004)
struct Tiny : ::testing::Test {
  PointCloud b = cloud({{0, 0, 0, 10, 20, 30},
                        {0.1f, 0, 0, 100, 100, 100},
                        {0.2f, 0, 0, 0, 0, 0},
                        {0.5f, 0, 0, 255, 255, 255}});
  PointCloud t = cloud({{-1.0f, 0, 0.003f, 13, 24, 30},
                        {-0.9f, 0.004f, 0, 100, 100, 110},
                        {-0.8f, 0, 0.02f, 50, 50, 50}});
  PointCloud r = cloud({{0.0f, 0, 0.003f, 13, 24, 30},
                        {0.1f, 0.004f, 0, 100, 100, 110},
                        {0.2f, 0, 0.02f, 50, 50, 50}});
};

TEST_F(Tiny, OverlapIsShareOfBasePointsWithinDelta) {
  auto m = compute_merge_metrics(b, t, r, 0.005);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->overlap, 0.5);
}

TEST_F(Tiny, DistanceErrorIsAMeanNotASum) {
  auto m = compute_merge_metrics(b, t, r, 0.005);
  ASSERT_TRUE(m.ok());
  const double expected = (0.003 + 0.004 + 0.02 + std::sqrt(0.09 + 0.0004)) / 4.0;
  EXPECT_NEAR(m->distance_error, expected, 1e-6);
}

TEST_F(Tiny, ColourErrorOnlyOverOverlappingPoints) {
  auto m = compute_merge_metrics(b, t, r, 0.005);
  ASSERT_TRUE(m.ok());
  // b0 vs r0: (3, 4, 0) -> 5; b1 vs r1: (0, 0, 10) -> 10; mean 7.5
  EXPECT_NEAR(m->colour_error, 7.5, 1e-9);
}

TEST_F(Tiny, ColourAverageAndDeviationDifferences) {
  auto m = compute_merge_metrics(b, t, r, 0.005);
  ASSERT_TRUE(m.ok());
  // r+g+b per point: B = {60, 300, 0, 765}, T = {67, 310, 150}
  const double mb = (60 + 300 + 0 + 765) / 4.0, mt = (67 + 310 + 150) / 3.0;
  EXPECT_NEAR(m->colour_avg_diff, std::abs(mb - mt), 1e-9);
  auto sd = [](std::vector<double> v) {
    double m = 0, s = 0;
    for (double x : v) m += x;
    m /= v.size();
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / v.size());
  };
  EXPECT_NEAR(m->colour_dev_diff, std::abs(sd({60, 300, 0, 765}) - sd({67, 310, 150})), 1e-9);
}

TEST_F(Tiny, SizeAndSpreadDifferences) {
  auto m = compute_merge_metrics(b, t, r, 0.005);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->size_diff, 1.0);
  // spread(B) = 0.5; spread(T) = |t0 - t2| = sqrt(0.2^2 + 0.017^2)
  const double st = std::sqrt(0.2 * 0.2 + 0.017 * 0.017);
  EXPECT_NEAR(m->spread_diff, std::abs(0.5 - st), 1e-6);
}

TEST_F(Tiny, NoOverlapGivesMaximalColourError) {
  auto m = compute_merge_metrics(b, t, r, 0.001);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->overlap, 0.0);
  EXPECT_DOUBLE_EQ(m->colour_error, kMaxColourDistance);
}

TEST_F(Tiny, VectorOrderMatchesNames) {
  auto m = compute_merge_metrics(b, t, r, 0.005);
  ASSERT_TRUE(m.ok());
  const auto v = m->to_vector();
  EXPECT_EQ(std::string(MergeMetrics::names()[0]), "overlap");
  EXPECT_DOUBLE_EQ(v[0], m->overlap);
  EXPECT_DOUBLE_EQ(v[6], m->spread_diff);
  EXPECT_DOUBLE_EQ(MergeMetrics::from_vector(v).colour_error, m->colour_error);
}

TEST_F(Tiny, BadInputIsAnError) {
  EXPECT_FALSE(compute_merge_metrics(PointCloud{}, t, r).ok());
  EXPECT_FALSE(compute_merge_metrics(b, t, cloud({{0, 0, 0, 0, 0, 0}})).ok());
  EXPECT_FALSE(compute_merge_metrics(b, t, r, 0.0).ok());
  PointCloud nan = b;
  nan.points[1].z = std::numeric_limits<float>::quiet_NaN();
  auto m = compute_merge_metrics(nan, t, r);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().field, "base.points[1]");
}

double brute_diameter(const PointCloud& c) {
  double best = 0;
  for (std::size_t i = 0; i < c.size(); ++i)
    for (std::size_t j = i + 1; j < c.size(); ++j) {
      const auto& a = c.points[i];
      const auto& b = c.points[j];
      const double dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
      best = std::max(best, std::sqrt(dx * dx + dy * dy + dz * dz));
    }
  return best;
}

TEST(Spread, EqualsBruteForceDiameterOnRandomClouds) {
  std::mt19937_64 rng(2024);
  for (int trial = 0; trial < 30; ++trial) {
    std::uniform_int_distribution<int> n(2, 1500);
    std::normal_distribution<float> g(0, 0.1f);
    std::uniform_real_distribution<float> u(-0.2f, 0.2f);
    PointCloud c;
    const int count = n(rng);
    const int kind = trial % 3;
    for (int i = 0; i < count; ++i) {
      ColoredPoint p;
      if (kind == 0) {  // cube
        p.x = u(rng), p.y = u(rng), p.z = u(rng);
      } else if (kind == 1) {  // sphere shell: many near-diameters
        Eigen::Vector3f v(g(rng), g(rng), g(rng));
        v = 0.15f * v.normalized();
        p.x = v.x(), p.y = v.y(), p.z = v.z();
      } else {  // anisotropic blob
        p.x = 3 * g(rng), p.y = g(rng), p.z = 0.2f * g(rng);
      }
      c.points.push_back(p);
    }
    EXPECT_NEAR(cloud_diameter(c), brute_diameter(c), 1e-6) << "trial " << trial;
  }
}

}  // namespace
}  // namespace grasplab::learning
