// Plain geometric value types shared by all modules. SI units: metres,
// radians. Every pose names the frame it is expressed in.
#pragma once

#include <array>
#include <cmath>
#include <string>

namespace grasplab {

// Frame names used across the project (ROS conventions).
//   base_link: the PR2's base, x forward, y left, z up, origin on the floor
//              under the robot's centre. Every pose on the wire and in the
//              database is in this frame unless it says otherwise.
//   world:     the simulator's frame; identical to base_link here because
//              the robot does not drive.
inline constexpr const char* kBaseFrame = "base_link";

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

// Unit quaternion, Hamilton convention, w first.
struct Quaternion {
  double w = 1, x = 0, y = 0, z = 0;
};

struct Pose {
  Vec3 position;
  Quaternion orientation;
  std::string frame = kBaseFrame;
};

inline bool is_finite(const Vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}
inline bool is_finite(const Quaternion& q) {
  return std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
}
inline bool is_finite(const Pose& p) { return is_finite(p.position) && is_finite(p.orientation); }

}  // namespace grasplab
