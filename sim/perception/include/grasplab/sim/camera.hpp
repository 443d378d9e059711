// Pinhole camera models of the PR2's sensors and pixel <-> point helpers.
//
// Frames: a camera pose is its *optical* frame (ROS convention: x right,
// y down, z forward along the optical axis) expressed in world / base_link,
// given as `world_from_camera` (maps optical-frame coordinates to world).
// Pixels: (u, v) with u = column, v = row from the top; integer values are
// pixel centres, so the image spans u in [-0.5, width - 0.5]. Units: metres,
// radians, pixels.
#pragma once

#include <optional>

#include <Eigen/Geometry>

namespace grasplab::sim {

struct CameraIntrinsics {
  int width = 640;    // pixels, 1..4096
  int height = 480;   // pixels, 1..4096
  double fx = 525.0;  // focal lengths, pixels
  double fy = 525.0;
  double cx = 319.5;  // principal point, pixels
  double cy = 239.5;
  double near_m = 0.3;  // clipping range of the renderer, metres, 0 < near < far
  double far_m = 6.0;

  // Symmetric pinhole with the given full fields of view (radians, in
  // (0, pi)); the principal point is the image centre ((w-1)/2, (h-1)/2).
  static CameraIntrinsics from_fov(int w, int h, double hfov_rad, double vfov_rad, double near_m,
                                   double far_m);

  // Full fields of view implied by fx, fy (radians).
  double hfov() const;
  double vfov() const;
  // True when sizes are in 1..4096, focal lengths positive and finite, and
  // 0 < near_m < far_m.
  bool valid() const;
};

// PR2 head Kinect (RGB-D): 640x480, ~57 x 43 degrees, 0.3 .. 6 m.
CameraIntrinsics kinect_intrinsics();
// PR2 forearm camera (RGB): 640x480, ~90 degrees horizontal, 0.05 .. 5 m.
CameraIntrinsics forearm_intrinsics();

// A point in the optical frame (metres) -> pixel (u, v). Empty when the point
// is not in front of the camera (z <= 0). The pixel may lie outside the image.
std::optional<Eigen::Vector2d> project(const CameraIntrinsics& k, const Eigen::Vector3d& p_camera);
// Same, from a world point and the camera pose in world.
std::optional<Eigen::Vector2d> project_world(const CameraIntrinsics& k,
                                             const Eigen::Isometry3d& world_from_camera,
                                             const Eigen::Vector3d& p_world);
// Pixel (u, v) with depth z along the optical axis (metres) -> point in the
// optical frame.
Eigen::Vector3d unproject(const CameraIntrinsics& k, double u, double v, double depth_m);

// An optical-frame pose at `eye` looking at `target` (world coordinates),
// with image "up" as close as possible to `world_up`. For tests and scenes.
Eigen::Isometry3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                          const Eigen::Vector3d& world_up = Eigen::Vector3d::UnitZ());

}  // namespace grasplab::sim
