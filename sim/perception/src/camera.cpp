#include "grasplab/sim/camera.hpp"

#include <cmath>

namespace grasplab::sim {

CameraIntrinsics CameraIntrinsics::from_fov(int w, int h, double hfov_rad, double vfov_rad,
                                            double near_m, double far_m) {
  CameraIntrinsics k;
  k.width = w;
  k.height = h;
  k.fx = (w / 2.0) / std::tan(hfov_rad / 2.0);
  k.fy = (h / 2.0) / std::tan(vfov_rad / 2.0);
  k.cx = (w - 1) / 2.0;
  k.cy = (h - 1) / 2.0;
  k.near_m = near_m;
  k.far_m = far_m;
  return k;
}

double CameraIntrinsics::hfov() const {
  return 2.0 * std::atan((width / 2.0) / fx);
}
double CameraIntrinsics::vfov() const {
  return 2.0 * std::atan((height / 2.0) / fy);
}

bool CameraIntrinsics::valid() const {
  auto finite = [](double v) { return std::isfinite(v); };
  return width >= 1 && width <= 4096 && height >= 1 && height <= 4096 && finite(fx) && fx > 0 &&
         finite(fy) && fy > 0 && finite(cx) && finite(cy) && finite(near_m) && finite(far_m) &&
         near_m > 0 && near_m < far_m;
}

CameraIntrinsics kinect_intrinsics() {
  constexpr double kDeg = M_PI / 180.0;
  return CameraIntrinsics::from_fov(640, 480, 57.0 * kDeg, 43.0 * kDeg, 0.3, 6.0);
}

CameraIntrinsics forearm_intrinsics() {
  constexpr double kDeg = M_PI / 180.0;
  // Square pixels: the vertical field follows from the horizontal one.
  const double hfov = 90.0 * kDeg;
  const double f = 320.0 / std::tan(hfov / 2.0);
  const double vfov = 2.0 * std::atan(240.0 / f);
  return CameraIntrinsics::from_fov(640, 480, hfov, vfov, 0.05, 5.0);
}

std::optional<Eigen::Vector2d> project(const CameraIntrinsics& k, const Eigen::Vector3d& p) {
  if (!(p.z() > 0) || !p.allFinite()) return std::nullopt;
  return Eigen::Vector2d(k.fx * p.x() / p.z() + k.cx, k.fy * p.y() / p.z() + k.cy);
}

std::optional<Eigen::Vector2d> project_world(const CameraIntrinsics& k,
                                             const Eigen::Isometry3d& world_from_camera,
                                             const Eigen::Vector3d& p_world) {
  return project(k, world_from_camera.inverse() * p_world);
}

Eigen::Vector3d unproject(const CameraIntrinsics& k, double u, double v, double depth_m) {
  return {(u - k.cx) * depth_m / k.fx, (v - k.cy) * depth_m / k.fy, depth_m};
}

Eigen::Isometry3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                          const Eigen::Vector3d& world_up) {
  Eigen::Vector3d z = (target - eye).normalized();
  // image y points down: opposite to the up direction projected on the image plane
  Eigen::Vector3d up = world_up.normalized();
  if (std::abs(z.dot(up)) > 0.999) up = z.unitOrthogonal();
  Eigen::Vector3d x = z.cross(up).normalized();  // image right
  Eigen::Vector3d y = z.cross(x).normalized();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear().col(0) = x;
  t.linear().col(1) = y;
  t.linear().col(2) = z;
  t.translation() = eye;
  return t;
}

}  // namespace grasplab::sim
