// Binary WebSocket frames of grasplab.v1 (docs/protocol.md). All integers
// and floats little-endian; read byte by byte (no unaligned casts).
//
// Header, 32 bytes:
//   off 0  char[4] magic "GLBF"
//   off 4  uint8   version = 1
//   off 5  uint8   kind: 1 = camera JPEG, 2 = object clouds
//   off 6  uint8   camera: 0 head, 1 left_forearm, 2 right_forearm (clouds: 0 = head)
//   off 7  uint8   reserved = 0
//   off 8  uint32  sequence number (per camera / per cloud stream, from 1)
//   off 12 float64 sim time (s)
//   off 20 uint64  scene version
//   off 28 uint32  payload length (bytes following the header)
// Kind 1 payload: one JPEG (FF D8 ...).
// Kind 2 payload: uint16 object count (<= kMaxFrameObjects), then per object:
//   uint16 object id (the cluster's ground-truth label, 1-based; 0 unknown)
//   uint32 point count n (<= kMaxCloudPoints)
//   float32 origin x, y, z (m, base_link)
//   int16[3n] positions x,y,z per point, millimetres relative to the origin
//   uint8[3n] colours r,g,b per point
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::live {

inline constexpr std::size_t kFrameHeaderBytes = 32;
inline constexpr std::uint8_t kFrameVersion = 1;
inline constexpr std::size_t kMaxFrameObjects = 256;
inline constexpr std::size_t kMaxFramePayload = 32 * 1024 * 1024;

enum class FrameKind : std::uint8_t { kCameraJpeg = 1, kObjectClouds = 2 };

struct FrameHeader {
  FrameKind kind = FrameKind::kCameraJpeg;
  std::uint8_t camera = 0;  // 0..2
  std::uint32_t sequence = 0;
  double sim_time = 0;  // s
  std::uint64_t scene_version = 0;
  std::uint32_t payload_bytes = 0;
};

// One object of a cloud frame; positions in base_link (metres), quantised
// to 1 mm around `origin` on the wire (points farther than 32.767 m from
// the origin are clamped).
struct FrameObject {
  std::uint16_t id = 0;
  Vec3 origin;
  std::vector<ColoredPoint> points;
};

std::vector<std::uint8_t> encode_camera_frame(const FrameHeader& h,
                                              std::span<const std::uint8_t> jpeg);
// Origins are chosen as each cloud's bounding-box centre.
std::vector<std::uint8_t> encode_cloud_frame(const FrameHeader& h,
                                             const std::vector<FrameObject>& objects);

// Decoders (for tests and the bot client). Errors ("corrupt", field names
// the part): short buffer, bad magic/version/kind/camera, payload length
// not matching, counts beyond the limits, trailing bytes.
Result<FrameHeader> decode_frame_header(std::span<const std::uint8_t> frame);
// The JPEG bytes of a kind-1 frame.
Result<std::span<const std::uint8_t>> decode_camera_frame(std::span<const std::uint8_t> frame);
Result<std::vector<FrameObject>> decode_cloud_frame(std::span<const std::uint8_t> frame);

// A cloud frame of at most `max_bytes` (whole message, >= the header and
// object headers): every k-th point of each object is kept, the same k for
// all objects (the smallest that fits), so every object stays and the
// density drops evenly; header, objects, origins and the kept points'
// positions (to the millimetre) and colours are unchanged. A frame that
// fits already comes back as it is. For a participant's slow connection
// (stream_control.hpp: StreamController::cloud_byte_cap).
Result<std::vector<std::uint8_t>> thin_cloud_frame(std::span<const std::uint8_t> frame,
                                                   std::size_t max_bytes);

}  // namespace grasplab::live
