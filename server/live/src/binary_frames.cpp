#include "grasplab/live/binary_frames.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

namespace grasplab::live {
namespace {

constexpr char kMagic[4] = {'G', 'L', 'B', 'F'};

class Writer {
 public:
  explicit Writer(std::vector<std::uint8_t>& out) : out_(out) {}
  void u8(std::uint8_t v) { out_.push_back(v); }
  void u16(std::uint16_t v) { put(v, 2); }
  void u32(std::uint32_t v) { put(v, 4); }
  void u64(std::uint64_t v) { put(v, 8); }
  void i16(std::int16_t v) { put(static_cast<std::uint16_t>(v), 2); }
  void f32(float v) {
    std::uint32_t b;
    std::memcpy(&b, &v, 4);
    put(b, 4);
  }
  void f64(double v) {
    std::uint64_t b;
    std::memcpy(&b, &v, 8);
    put(b, 8);
  }

 private:
  void put(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::vector<std::uint8_t>& out_;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> in) : in_(in) {}
  bool has(std::size_t n) const { return in_.size() - pos_ >= n; }
  std::size_t left() const { return in_.size() - pos_; }
  std::uint8_t u8() { return in_[pos_++]; }
  std::uint16_t u16() { return static_cast<std::uint16_t>(get(2)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(get(4)); }
  std::uint64_t u64() { return get(8); }
  std::int16_t i16() { return static_cast<std::int16_t>(static_cast<std::uint16_t>(get(2))); }
  float f32() {
    const std::uint32_t b = u32();
    float v;
    std::memcpy(&v, &b, 4);
    return v;
  }
  double f64() {
    const std::uint64_t b = u64();
    double v;
    std::memcpy(&v, &b, 8);
    return v;
  }
  std::size_t pos() const { return pos_; }

 private:
  std::uint64_t get(int n) {
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(in_[pos_++]) << (8 * i);
    return v;
  }
  std::span<const std::uint8_t> in_;
  std::size_t pos_ = 0;
};

void write_header(Writer& w, const FrameHeader& h, std::size_t payload) {
  for (char c : kMagic) w.u8(static_cast<std::uint8_t>(c));
  w.u8(kFrameVersion);
  w.u8(static_cast<std::uint8_t>(h.kind));
  w.u8(h.camera);
  w.u8(0);
  w.u32(h.sequence);
  w.f64(h.sim_time);
  w.u64(h.scene_version);
  w.u32(static_cast<std::uint32_t>(payload));
}

Error corrupt(std::string message, std::string field) {
  return make_error("corrupt", std::move(message), std::move(field));
}

std::int16_t quantise(double metres) {
  const double mm = std::round(metres * 1000.0);
  if (!(mm >= -32767.0)) return -32767;  // also NaN
  if (mm > 32767.0) return 32767;
  return static_cast<std::int16_t>(mm);
}

}  // namespace

std::vector<std::uint8_t> encode_camera_frame(const FrameHeader& h,
                                              std::span<const std::uint8_t> jpeg) {
  std::vector<std::uint8_t> out;
  out.reserve(kFrameHeaderBytes + jpeg.size());
  Writer w(out);
  FrameHeader hh = h;
  hh.kind = FrameKind::kCameraJpeg;
  write_header(w, hh, jpeg.size());
  out.insert(out.end(), jpeg.begin(), jpeg.end());
  return out;
}

std::vector<std::uint8_t> encode_cloud_frame(const FrameHeader& h,
                                             const std::vector<FrameObject>& objects) {
  const std::size_t count = std::min(objects.size(), kMaxFrameObjects);
  std::size_t payload = 2;
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t n = std::min(objects[i].points.size(), kMaxCloudPoints);
    payload += 2 + 4 + 12 + 9 * n;
  }
  std::vector<std::uint8_t> out;
  out.reserve(kFrameHeaderBytes + payload);
  Writer w(out);
  FrameHeader hh = h;
  hh.kind = FrameKind::kObjectClouds;
  write_header(w, hh, payload);
  w.u16(static_cast<std::uint16_t>(count));
  for (std::size_t i = 0; i < count; ++i) {
    const FrameObject& o = objects[i];
    const std::size_t n = std::min(o.points.size(), kMaxCloudPoints);
    w.u16(o.id);
    w.u32(static_cast<std::uint32_t>(n));
    w.f32(static_cast<float>(o.origin.x));
    w.f32(static_cast<float>(o.origin.y));
    w.f32(static_cast<float>(o.origin.z));
    const float ox = static_cast<float>(o.origin.x), oy = static_cast<float>(o.origin.y),
                oz = static_cast<float>(o.origin.z);
    for (std::size_t k = 0; k < n; ++k) {
      const ColoredPoint& p = o.points[k];
      w.i16(quantise(p.x - ox));
      w.i16(quantise(p.y - oy));
      w.i16(quantise(p.z - oz));
    }
    for (std::size_t k = 0; k < n; ++k) {
      w.u8(o.points[k].r);
      w.u8(o.points[k].g);
      w.u8(o.points[k].b);
    }
  }
  return out;
}

Result<FrameHeader> decode_frame_header(std::span<const std::uint8_t> frame) {
  if (frame.size() < kFrameHeaderBytes)
    return corrupt("frame shorter than its 32-byte header", "header");
  Reader r(frame);
  for (char c : kMagic)
    if (r.u8() != static_cast<std::uint8_t>(c)) return corrupt("bad magic (not GLBF)", "magic");
  if (r.u8() != kFrameVersion) return corrupt("unsupported frame version (1 expected)", "version");
  FrameHeader h;
  const std::uint8_t kind = r.u8();
  if (kind != 1 && kind != 2) return corrupt("frame kind must be 1 or 2", "kind");
  h.kind = static_cast<FrameKind>(kind);
  h.camera = r.u8();
  if (h.camera > 2) return corrupt("camera must be 0..2", "camera");
  if (r.u8() != 0) return corrupt("reserved byte must be 0", "reserved");
  h.sequence = r.u32();
  h.sim_time = r.f64();
  h.scene_version = r.u64();
  h.payload_bytes = r.u32();
  if (!std::isfinite(h.sim_time)) return corrupt("sim time is not finite", "sim_time");
  if (h.payload_bytes > kMaxFramePayload) return corrupt("payload too large", "payload_length");
  if (frame.size() - kFrameHeaderBytes != h.payload_bytes)
    return corrupt("payload length does not match the frame size", "payload_length");
  return h;
}

Result<std::span<const std::uint8_t>> decode_camera_frame(std::span<const std::uint8_t> frame) {
  Result<FrameHeader> h = decode_frame_header(frame);
  if (!h) return h.error();
  if (h->kind != FrameKind::kCameraJpeg) return corrupt("not a camera frame", "kind");
  std::span<const std::uint8_t> jpeg = frame.subspan(kFrameHeaderBytes);
  if (jpeg.size() < 3 || jpeg[0] != 0xFF || jpeg[1] != 0xD8 || jpeg[2] != 0xFF)
    return corrupt("payload is not a JPEG", "payload");
  return jpeg;
}

Result<std::vector<FrameObject>> decode_cloud_frame(std::span<const std::uint8_t> frame) {
  Result<FrameHeader> h = decode_frame_header(frame);
  if (!h) return h.error();
  if (h->kind != FrameKind::kObjectClouds) return corrupt("not a cloud frame", "kind");
  Reader r(frame.subspan(kFrameHeaderBytes));
  if (!r.has(2)) return corrupt("missing object count", "objects");
  const std::size_t count = r.u16();
  if (count > kMaxFrameObjects) return corrupt("more than 256 objects", "objects");
  std::vector<FrameObject> out;
  out.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::string field = "objects[" + std::to_string(i) + "]";
    if (!r.has(18)) return corrupt("object header truncated", field);
    FrameObject o;
    o.id = r.u16();
    const std::size_t n = r.u32();
    if (n > kMaxCloudPoints) return corrupt("point count beyond the limit", field + ".count");
    const float ox = r.f32(), oy = r.f32(), oz = r.f32();
    if (!std::isfinite(ox) || !std::isfinite(oy) || !std::isfinite(oz))
      return corrupt("origin is not finite", field + ".origin");
    if (r.left() / 9 < n) return corrupt("points truncated", field + ".points");
    o.origin = {ox, oy, oz};
    o.points.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      ColoredPoint& p = o.points[k];
      p.x = ox + static_cast<float>(r.i16()) / 1000.0f;
      p.y = oy + static_cast<float>(r.i16()) / 1000.0f;
      p.z = oz + static_cast<float>(r.i16()) / 1000.0f;
    }
    for (std::size_t k = 0; k < n; ++k) {
      ColoredPoint& p = o.points[k];
      p.r = r.u8();
      p.g = r.u8();
      p.b = r.u8();
    }
    out.push_back(std::move(o));
  }
  if (r.left() != 0) return corrupt("trailing bytes after the last object", "payload");
  return out;
}

Result<std::vector<std::uint8_t>> thin_cloud_frame(std::span<const std::uint8_t> frame,
                                                   std::size_t max_bytes) {
  Result<FrameHeader> h = decode_frame_header(frame);
  if (!h) return h.error();
  Result<std::vector<FrameObject>> objects = decode_cloud_frame(frame);
  if (!objects) return objects.error();
  if (frame.size() <= max_bytes) return std::vector<std::uint8_t>(frame.begin(), frame.end());
  // fixed part: header, object count, 18 bytes per object; 9 bytes a point
  const std::size_t fixed = kFrameHeaderBytes + 2 + 18 * objects->size();
  std::size_t points = 0;
  for (const FrameObject& o : *objects) points += o.points.size();
  const std::size_t room = max_bytes > fixed ? (max_bytes - fixed) / 9 : 0;
  // stride k keeps ceil(n / k) points of an object of n
  std::size_t k = room > 0 ? std::max<std::size_t>(1, points / room) : points + 1;
  auto kept = [&](std::size_t stride) {
    std::size_t n = 0;
    for (const FrameObject& o : *objects) n += (o.points.size() + stride - 1) / stride;
    return n;
  };
  while (k <= points && kept(k) > room) ++k;
  for (FrameObject& o : *objects) {
    std::vector<ColoredPoint> thin;
    thin.reserve(o.points.size() / k + 1);
    for (std::size_t i = 0; i < o.points.size(); i += k) thin.push_back(o.points[i]);
    o.points = std::move(thin);
  }
  return encode_cloud_frame(*h, *objects);
}

}  // namespace grasplab::live
