#include "grasplab/sim/camera.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace grasplab::sim {
namespace {

TEST(Camera, KinectFieldOfViewMatchesThePr2Sensor) {
  const CameraIntrinsics k = kinect_intrinsics();
  EXPECT_EQ(k.width, 640);
  EXPECT_EQ(k.height, 480);
  EXPECT_NEAR(k.hfov() * 180 / M_PI, 57.0, 0.01);
  EXPECT_NEAR(k.vfov() * 180 / M_PI, 43.0, 0.01);
  EXPECT_TRUE(k.valid());
  EXPECT_NEAR(forearm_intrinsics().hfov() * 180 / M_PI, 90.0, 0.01);
}

TEST(Camera, ProjectUnprojectRoundTrip) {
  const CameraIntrinsics k = kinect_intrinsics();
  for (double u : {0.0, 100.5, 319.5, 639.0})
    for (double v : {0.0, 239.5, 479.0})
      for (double z : {0.5, 1.7, 4.0}) {
        const Eigen::Vector3d p = unproject(k, u, v, z);
        EXPECT_NEAR(p.z(), z, 1e-12);
        auto px = project(k, p);
        ASSERT_TRUE(px);
        EXPECT_NEAR(px->x(), u, 1e-9);
        EXPECT_NEAR(px->y(), v, 1e-9);
      }
  EXPECT_FALSE(project(k, Eigen::Vector3d(0, 0, -1)));
  EXPECT_FALSE(project(k, Eigen::Vector3d(0, 0, 0)));
}

TEST(Camera, LookAtPutsTheTargetOnTheOpticalAxisWithImageUpAlongWorldUp) {
  const Eigen::Isometry3d cam = look_at({0, 0, 1.5}, {1, 0, 0.7});
  const CameraIntrinsics k = kinect_intrinsics();
  auto c = project_world(k, cam, {1, 0, 0.7});
  ASSERT_TRUE(c);
  EXPECT_NEAR(c->x(), k.cx, 1e-9);
  EXPECT_NEAR(c->y(), k.cy, 1e-9);
  // a point higher in the world appears higher (smaller v) in the image
  auto up = project_world(k, cam, {1, 0, 0.9});
  ASSERT_TRUE(up);
  EXPECT_LT(up->y(), c->y());
  // a point to the robot's left (+y) appears on the left (smaller u)
  auto left = project_world(k, cam, {1, 0.2, 0.7});
  ASSERT_TRUE(left);
  EXPECT_LT(left->x(), c->x());
}

TEST(Camera, InvalidIntrinsicsAreDetected) {
  CameraIntrinsics k = kinect_intrinsics();
  k.near_m = 7;
  EXPECT_FALSE(k.valid());
  k = kinect_intrinsics();
  k.fx = NAN;
  EXPECT_FALSE(k.valid());
  k = kinect_intrinsics();
  k.width = 0;
  EXPECT_FALSE(k.valid());
}

}  // namespace
}  // namespace grasplab::sim
