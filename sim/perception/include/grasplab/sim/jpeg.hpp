// JPEG encoding of camera frames (TurboJPEG) and decoding for tests, bots
// and texture import.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab::sim {

// Largest image the codec accepts, either side (pixels).
inline constexpr int kMaxJpegSide = 8192;

// Keeps one TurboJPEG compressor and its output buffer across calls. One
// thread at a time.
class JpegEncoder {
 public:
  JpegEncoder();
  ~JpegEncoder();
  JpegEncoder(const JpegEncoder&) = delete;
  JpegEncoder& operator=(const JpegEncoder&) = delete;

  // Encodes width x height RGB (3 bytes per pixel, rows top to bottom) with
  // 4:2:0 chroma subsampling. Errors: "invalid_argument" for a null pointer,
  // sizes outside 1..kMaxJpegSide (field "width"/"height") or quality
  // outside 1..100 (field "quality"); "internal" when TurboJPEG fails.
  Result<std::vector<std::uint8_t>> encode_rgb(const std::uint8_t* rgb, int width, int height,
                                               int quality);
  // Same, into a caller-owned vector (reused; no allocation once sized).
  Status encode_rgb_into(const std::uint8_t* rgb, int width, int height, int quality,
                         std::vector<std::uint8_t>& out);

 private:
  void* handle_ = nullptr;
  // worst-case-sized output buffer TurboJPEG writes into (never reallocated)
  std::vector<std::uint8_t> scratch_;
};

struct DecodedImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;  // rows top to bottom
};

// Decodes a JPEG into RGB. Errors: "corrupt" (not a JPEG / truncated),
// "out_of_range" (a side larger than max_side, field "width"/"height").
Result<DecodedImage> decode_jpeg(std::span<const std::uint8_t> data, int max_side = kMaxJpegSide);

// Decodes a PNG (any bit depth / palette / alpha, alpha dropped) into RGB.
// Errors as decode_jpeg.
Result<DecodedImage> decode_png(std::span<const std::uint8_t> data, int max_side = kMaxJpegSide);

// Peak signal-to-noise ratio (dB) between two images of the same size;
// infinity when identical, 0 when sizes differ.
double psnr_rgb(std::span<const std::uint8_t> a, std::span<const std::uint8_t> b);

}  // namespace grasplab::sim
