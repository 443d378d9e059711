// Helpers shared by the learning tests: transform error measures.
#pragma once

#include <Eigen/Geometry>
#include <cmath>

namespace grasplab::learning::testing {

inline double rotation_error_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const Eigen::AngleAxisd d(a.linear().transpose() * b.linear());
  return std::abs(d.angle()) * 180.0 / 3.14159265358979323846;
}
inline double translation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

}  // namespace grasplab::learning::testing
