#include "grasplab/core/point_cloud.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace grasplab {
namespace {

constexpr std::size_t kHeaderBytes = 12;
constexpr std::size_t kPointBytes = 15;
constexpr std::size_t kMaxFrameName = 64;

void put_u16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v & 0xff));
  out.push_back(static_cast<std::uint8_t>(v >> 8));
}
void put_u32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xff));
}
void put_f32(std::vector<std::uint8_t>& out, float f) {
  std::uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(out, v);
}
std::uint16_t get_u16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t get_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
float get_f32(const std::uint8_t* p) {
  std::uint32_t v = get_u32(p);
  float f;
  std::memcpy(&f, &v, 4);
  return f;
}

}  // namespace

std::vector<std::uint8_t> encode_cloud_blob(const PointCloud& cloud) {
  const std::string frame = cloud.frame.substr(0, kMaxFrameName);
  std::vector<std::uint8_t> out;
  out.reserve(kHeaderBytes + frame.size() + cloud.points.size() * kPointBytes);
  for (const char c : {'G', 'L', 'P', 'C'}) out.push_back(static_cast<std::uint8_t>(c));
  put_u16(out, 1);
  put_u16(out, static_cast<std::uint16_t>(frame.size()));
  put_u32(out, static_cast<std::uint32_t>(cloud.points.size()));
  out.insert(out.end(), frame.begin(), frame.end());
  for (const ColoredPoint& p : cloud.points) {
    put_f32(out, p.x);
    put_f32(out, p.y);
    put_f32(out, p.z);
    out.push_back(p.r);
    out.push_back(p.g);
    out.push_back(p.b);
  }
  return out;
}

Result<PointCloud> decode_cloud_blob(std::span<const std::uint8_t> blob) {
  if (blob.size() < kHeaderBytes)
    return make_error("corrupt", "point cloud blob shorter than its 12-byte header");
  if (std::memcmp(blob.data(), "GLPC", 4) != 0)
    return make_error("corrupt", "point cloud blob does not start with magic GLPC");
  const std::uint16_t version = get_u16(blob.data() + 4);
  if (version != 1)
    return make_error("corrupt", "point cloud blob version " + std::to_string(version) +
                                     " is not supported (expected 1)");
  const std::size_t frame_len = get_u16(blob.data() + 6);
  const std::size_t count = get_u32(blob.data() + 8);
  if (frame_len > kMaxFrameName)
    return make_error("corrupt", "point cloud frame name longer than 64 bytes");
  if (count > kMaxCloudPoints)
    return make_error("corrupt", "point cloud has " + std::to_string(count) +
                                     " points, more than the limit of " +
                                     std::to_string(kMaxCloudPoints));
  const std::size_t expected = kHeaderBytes + frame_len + count * kPointBytes;
  if (blob.size() != expected)
    return make_error("corrupt", "point cloud blob is " + std::to_string(blob.size()) +
                                     " bytes, header says " + std::to_string(expected));
  PointCloud cloud;
  cloud.frame.assign(reinterpret_cast<const char*>(blob.data() + kHeaderBytes), frame_len);
  cloud.points.resize(count);
  const std::uint8_t* p = blob.data() + kHeaderBytes + frame_len;
  for (std::size_t i = 0; i < count; ++i, p += kPointBytes) {
    ColoredPoint& q = cloud.points[i];
    q.x = get_f32(p);
    q.y = get_f32(p + 4);
    q.z = get_f32(p + 8);
    if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z))
      return make_error("corrupt", "point " + std::to_string(i) + " has a non-finite coordinate");
    q.r = p[12];
    q.g = p[13];
    q.b = p[14];
  }
  return cloud;
}

CloudBounds cloud_bounds(const PointCloud& cloud) {
  CloudBounds b;
  if (cloud.points.empty()) return b;
  const ColoredPoint& f = cloud.points.front();
  b.min[0] = b.max[0] = f.x;
  b.min[1] = b.max[1] = f.y;
  b.min[2] = b.max[2] = f.z;
  for (const ColoredPoint& p : cloud.points) {
    const float c[3] = {p.x, p.y, p.z};
    for (int k = 0; k < 3; ++k) {
      b.min[k] = std::min(b.min[k], c[k]);
      b.max[k] = std::max(b.max[k], c[k]);
    }
  }
  return b;
}

}  // namespace grasplab
