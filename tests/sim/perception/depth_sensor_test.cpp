#include "grasplab/sim/depth_sensor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

namespace grasplab::sim {
namespace {

constexpr int kW = 640, kH = 480;

std::vector<float> flat(float z) {
  return std::vector<float>(kW * kH, z);
}

struct Stats {
  double mean = 0, sd = 0;
  int valid = 0;
};

Stats error_stats(const std::vector<float>& noisy, float truth) {
  Stats s;
  double sum = 0, sq = 0;
  for (float z : noisy) {
    if (z == 0) continue;
    ++s.valid;
    sum += z - truth;
    sq += (z - truth) * (z - truth);
  }
  s.mean = sum / s.valid;
  s.sd = std::sqrt(sq / s.valid - s.mean * s.mean);
  return s;
}

TEST(DepthNoise, AxialNoiseGrowsWithTheSquareOfDistance) {
  DepthNoiseModel m;
  m.random_dropout = 0;
  auto d1 = flat(1.0f), d2 = flat(2.0f), d3 = flat(3.0f);
  apply_depth_noise(d1, kW, kH, m, 1);
  apply_depth_noise(d2, kW, kH, m, 2);
  apply_depth_noise(d3, kW, kH, m, 3);
  const Stats s1 = error_stats(d1, 1.0f), s2 = error_stats(d2, 2.0f), s3 = error_stats(d3, 3.0f);
  // measured spread = Gaussian sigma(z) combined with the quantisation step (uniform)
  auto expected = [&](double z) {
    const double q = m.quant_step_at(z);
    return std::sqrt(m.sigma_at(z) * m.sigma_at(z) + q * q / 12.0);
  };
  EXPECT_NEAR(s1.sd, expected(1.0), 0.1 * expected(1.0));
  EXPECT_NEAR(s2.sd, expected(2.0), 0.1 * expected(2.0));
  EXPECT_NEAR(s3.sd, expected(3.0), 0.1 * expected(3.0));
  EXPECT_GT(s2.sd / s1.sd, 3.0);  // (2-0.4)^2 vs (1-0.4)^2 growth, not linear
  EXPECT_NEAR(s1.mean, 0.0, 0.0005);
  EXPECT_NEAR(s2.mean, 0.0, 0.002);
  EXPECT_EQ(s1.valid, kW * kH);
}

TEST(DepthNoise, DepthIsQuantisedInDisparityStepsOfAbout2p85mmAt1m) {
  DepthNoiseModel m;
  m.random_dropout = 0;
  std::vector<float> ramp(kW * kH);
  for (int i = 0; i < kW * kH; ++i) ramp[i] = 0.95f + 0.1f * i / (kW * kH);
  m.enable_noise = false;
  apply_depth_noise(ramp, kW, kH, m, 5);
  std::set<float> levels(ramp.begin(), ramp.end());
  levels.erase(0.0f);
  ASSERT_GT(levels.size(), 10u);
  std::vector<float> v(levels.begin(), levels.end());
  for (std::size_t i = 1; i < v.size(); ++i) {
    const double mid = 0.5 * (v[i] + v[i - 1]);
    EXPECT_NEAR(v[i] - v[i - 1], m.quant_step_at(mid), 0.02 * m.quant_step_at(mid));
  }
  EXPECT_NEAR(m.quant_step_at(1.0), 0.00285, 1e-9);
}

TEST(DepthNoise, OutOfRangeAndRandomDropoutsAreInvalid) {
  DepthNoiseModel m;
  auto near = flat(0.4f), far = flat(5.0f), ok = flat(1.5f);
  apply_depth_noise(near, kW, kH, m, 1);
  apply_depth_noise(far, kW, kH, m, 1);
  apply_depth_noise(ok, kW, kH, m, 1);
  EXPECT_EQ(std::count(near.begin(), near.end(), 0.0f), kW * kH);
  EXPECT_EQ(std::count(far.begin(), far.end(), 0.0f), kW * kH);
  const double dropped = std::count(ok.begin(), ok.end(), 0.0f) / double(kW * kH);
  EXPECT_NEAR(dropped, m.random_dropout, 0.001);
  // NaN / inf / negative inputs become invalid
  std::vector<float> junk = flat(1.0f);
  junk[10] = NAN;
  junk[11] = INFINITY;
  junk[12] = -1.0f;
  apply_depth_noise(junk, kW, kH, m, 1);
  EXPECT_EQ(junk[10], 0.0f);
  EXPECT_EQ(junk[11], 0.0f);
  EXPECT_EQ(junk[12], 0.0f);
}

TEST(DepthNoise, GrazingSurfacesAreInvalidFacingOnesAreNot) {
  DepthNoiseModel m;
  m.random_dropout = 0;
  m.edge_dropout = 0;
  // a plane tilted about the image's vertical axis by angle a: depth grows
  // along u by z * tan(a) / f per pixel (approximately)
  auto tilted = [&](double angle_deg) {
    std::vector<float> d(kW * kH);
    const double t = std::tan(angle_deg * M_PI / 180);
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u) {
        // exact: plane through (0,0,z0) with normal (sin a, 0, -cos a): z = z0 / (1 - x/z * tan a)
        const double xn = (u - 319.5) / m.focal_px;
        d[v * kW + u] = static_cast<float>(1.5 / (1.0 - xn * t));
      }
    return d;
  };
  auto facing = tilted(30), grazing = tilted(85);
  apply_depth_noise(facing, kW, kH, m, 9);
  apply_depth_noise(grazing, kW, kH, m, 9);
  // centre column region: angle between ray and normal ~ the tilt
  int facing_bad = 0, grazing_bad = 0, n = 0;
  for (int v = 100; v < 380; ++v)
    for (int u = 300; u < 340; ++u) {
      ++n;
      facing_bad += facing[v * kW + u] == 0;
      grazing_bad += grazing[v * kW + u] == 0;
    }
  EXPECT_EQ(facing_bad, 0);
  EXPECT_EQ(grazing_bad, n);
}

TEST(DepthNoise, EdgesOfObjectsLosePixels) {
  DepthNoiseModel m;
  m.random_dropout = 0;
  m.edge_dropout = 1.0;
  std::vector<float> d = flat(2.0f);
  for (int v = 200; v < 280; ++v)
    for (int u = 280; u < 360; ++u) d[v * kW + u] = 1.0f;  // an object in front of a wall
  apply_depth_noise(d, kW, kH, m, 4);
  // the wall pixels beside the object (far side of the jump) are invalid;
  // the object's own border (near side) and interiors are not
  EXPECT_EQ(d[240 * kW + 279], 0.0f);
  EXPECT_EQ(d[240 * kW + 360], 0.0f);
  EXPECT_EQ(d[199 * kW + 320], 0.0f);
  EXPECT_EQ(d[280 * kW + 320], 0.0f);
  EXPECT_GT(d[240 * kW + 280], 0.9f);
  EXPECT_GT(d[240 * kW + 359], 0.9f);
  EXPECT_GT(d[240 * kW + 320], 0.9f);
  EXPECT_GT(d[240 * kW + 100], 1.9f);
  // pixels next to no surface at all (depth 0) are edges too
  std::vector<float> hole = flat(1.5f);
  hole[240 * kW + 320] = 0;
  apply_depth_noise(hole, kW, kH, m, 4);
  EXPECT_EQ(hole[240 * kW + 321], 0.0f);
  EXPECT_GT(hole[240 * kW + 323], 1.4f);
}

TEST(DepthNoise, SameSeedSameImageOtherSeedOtherImage) {
  DepthNoiseModel m;
  auto a = flat(1.2f), b = flat(1.2f), c = flat(1.2f);
  apply_depth_noise(a, kW, kH, m, 77);
  apply_depth_noise(b, kW, kH, m, 77);
  apply_depth_noise(c, kW, kH, m, 78);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

TEST(DepthNoise, WrongSizeIsIgnored) {
  std::vector<float> d(100, 1.0f);
  apply_depth_noise(d, kW, kH, DepthNoiseModel{}, 1);
  EXPECT_EQ(d, std::vector<float>(100, 1.0f));
  apply_depth_noise(d, -1, 100, DepthNoiseModel{}, 1);
  EXPECT_EQ(d, std::vector<float>(100, 1.0f));
}

}  // namespace
}  // namespace grasplab::sim
