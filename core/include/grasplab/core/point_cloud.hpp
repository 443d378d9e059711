// A coloured point cloud and its documented binary blob format, used by the
// simulator (segmented objects), the database (demonstrations, models) and
// the learning core. Points are in metres in the frame named by `frame`.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab {

struct ColoredPoint {
  float x = 0, y = 0, z = 0;  // metres
  std::uint8_t r = 0, g = 0, b = 0;
};

struct PointCloud {
  std::string frame = "base_link";
  std::vector<ColoredPoint> points;

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
};

// Upper bound on the number of points in one stored or transmitted cloud.
// A 640x480 depth image has 307 200 pixels; an object cluster is far smaller.
inline constexpr std::size_t kMaxCloudPoints = 400'000;

// Blob format "GLPC" version 1 (little-endian), as stored in the database:
//   offset 0  char[4]  magic "GLPC"
//   offset 4  uint16   version = 1
//   offset 6  uint16   frame name length F (<= 64)
//   offset 8  uint32   point count N (<= kMaxCloudPoints)
//   offset 12 char[F]  frame name (UTF-8, not NUL-terminated)
//   then N records of 15 bytes: float32 x, y, z (metres), uint8 r, g, b.
// Decoding checks magic, version, sizes and that every coordinate is finite.
std::vector<std::uint8_t> encode_cloud_blob(const PointCloud& cloud);
Result<PointCloud> decode_cloud_blob(std::span<const std::uint8_t> blob);

// Axis-aligned bounds of a non-empty cloud (metres, in the cloud's frame).
struct CloudBounds {
  float min[3] = {0, 0, 0};
  float max[3] = {0, 0, 0};
};
CloudBounds cloud_bounds(const PointCloud& cloud);

}  // namespace grasplab
