// Conversions between the plain geometry types and Eigen. Only included by
// .cpp files and module-internal headers.
#pragma once

#include <Eigen/Geometry>

#include "grasplab/core/geometry.hpp"

namespace grasplab {

inline Eigen::Vector3d to_eigen(const Vec3& v) { return {v.x, v.y, v.z}; }
inline Vec3 from_eigen(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
inline Eigen::Quaterniond to_eigen(const Quaternion& q) { return {q.w, q.x, q.y, q.z}; }
inline Quaternion from_eigen(const Eigen::Quaterniond& q) { return {q.w(), q.x(), q.y(), q.z()}; }

// frame_from_pose: the rigid transform that maps coordinates in the pose's
// own frame into the frame the pose is expressed in.
inline Eigen::Isometry3d to_isometry(const Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = to_eigen(p.orientation).normalized().toRotationMatrix();
  t.translation() = to_eigen(p.position);
  return t;
}
inline Pose to_pose(const Eigen::Isometry3d& t, std::string frame = kBaseFrame) {
  Pose p;
  p.position = from_eigen(Eigen::Vector3d(t.translation()));
  p.orientation = from_eigen(Eigen::Quaterniond(t.rotation()).normalized());
  p.frame = std::move(frame);
  return p;
}

}  // namespace grasplab
