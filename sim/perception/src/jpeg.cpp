#include "grasplab/sim/jpeg.hpp"

#include <png.h>
#include <turbojpeg.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

namespace grasplab::sim {

JpegEncoder::JpegEncoder() : handle_(tjInitCompress()) {}

JpegEncoder::~JpegEncoder() {
  if (handle_) tjDestroy(static_cast<tjhandle>(handle_));
}

Status JpegEncoder::encode_rgb_into(const std::uint8_t* rgb, int width, int height, int quality,
                                    std::vector<std::uint8_t>& out) {
  if (!rgb) return make_error("invalid_argument", "no pixels given", "rgb");
  if (width < 1 || width > kMaxJpegSide)
    return make_error(
        "invalid_argument",
        "width " + std::to_string(width) + " outside 1.." + std::to_string(kMaxJpegSide), "width");
  if (height < 1 || height > kMaxJpegSide)
    return make_error(
        "invalid_argument",
        "height " + std::to_string(height) + " outside 1.." + std::to_string(kMaxJpegSide),
        "height");
  if (quality < 1 || quality > 100)
    return make_error("invalid_argument", "quality " + std::to_string(quality) + " outside 1..100",
                      "quality");
  if (!handle_) return make_error("internal", "TurboJPEG compressor could not be created");

  // compress into a scratch buffer sized for the worst case (TurboJPEG never
  // reallocates it; ~1.5 bytes per pixel), then copy out the few kB used
  const unsigned long cap = tjBufSize(width, height, TJSAMP_420);
  if (scratch_.size() < cap) scratch_.resize(cap);
  unsigned char* buf = scratch_.data();
  unsigned long size = cap;
  const int rc = tjCompress2(static_cast<tjhandle>(handle_), rgb, width, 0, height, TJPF_RGB, &buf,
                             &size, TJSAMP_420, quality, TJFLAG_NOREALLOC | TJFLAG_FASTDCT);
  if (rc != 0) {
    return make_error("internal", std::string("JPEG encoding failed: ") +
                                      tjGetErrorStr2(static_cast<tjhandle>(handle_)));
  }
  out.assign(scratch_.begin(), scratch_.begin() + static_cast<std::ptrdiff_t>(size));
  return ok_status();
}

Result<std::vector<std::uint8_t>> JpegEncoder::encode_rgb(const std::uint8_t* rgb, int width,
                                                          int height, int quality) {
  std::vector<std::uint8_t> out;
  Status s = encode_rgb_into(rgb, width, height, quality, out);
  if (!s) return s.error();
  return out;
}

Result<DecodedImage> decode_jpeg(std::span<const std::uint8_t> data, int max_side) {
  if (data.size() < 4 || data[0] != 0xFF || data[1] != 0xD8)
    return make_error("corrupt", "not a JPEG image (no SOI marker)", "data");
  if (data.size() > std::numeric_limits<unsigned long>::max() / 2)
    return make_error("out_of_range", "JPEG data too large", "data");
  tjhandle h = tjInitDecompress();
  if (!h) return make_error("internal", "TurboJPEG decompressor could not be created");
  int w = 0, ht = 0, subsamp = 0, colorspace = 0;
  if (tjDecompressHeader3(h, data.data(), static_cast<unsigned long>(data.size()), &w, &ht,
                          &subsamp, &colorspace) != 0) {
    std::string msg = tjGetErrorStr2(h);
    tjDestroy(h);
    return make_error("corrupt", "JPEG header unreadable: " + msg, "data");
  }
  if (w < 1 || w > max_side) {
    tjDestroy(h);
    return make_error("out_of_range",
                      "JPEG width " + std::to_string(w) + " outside 1.." + std::to_string(max_side),
                      "width");
  }
  if (ht < 1 || ht > max_side) {
    tjDestroy(h);
    return make_error(
        "out_of_range",
        "JPEG height " + std::to_string(ht) + " outside 1.." + std::to_string(max_side), "height");
  }
  DecodedImage img;
  img.width = w;
  img.height = ht;
  img.rgb.resize(static_cast<std::size_t>(w) * ht * 3);
  const int rc = tjDecompress2(h, data.data(), static_cast<unsigned long>(data.size()),
                               img.rgb.data(), w, 0, ht, TJPF_RGB, 0);
  // warnings (e.g. a truncated tail) still leave a usable image; errors do not
  if (rc != 0 && tjGetErrorCode(h) == TJERR_FATAL) {
    std::string msg = tjGetErrorStr2(h);
    tjDestroy(h);
    return make_error("corrupt", "JPEG data unreadable: " + msg, "data");
  }
  tjDestroy(h);
  return img;
}

Result<DecodedImage> decode_png(std::span<const std::uint8_t> data, int max_side) {
  png_image image;
  std::memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&image, data.data(), data.size())) {
    std::string msg = image.message;
    png_image_free(&image);
    return make_error("corrupt", "PNG header unreadable: " + msg, "data");
  }
  const int w = static_cast<int>(image.width), h = static_cast<int>(image.height);
  if (w < 1 || w > max_side || h < 1 || h > max_side) {
    png_image_free(&image);
    return make_error("out_of_range",
                      "PNG size " + std::to_string(w) + "x" + std::to_string(h) + " outside 1.." +
                          std::to_string(max_side),
                      w < 1 || w > max_side ? "width" : "height");
  }
  image.format = PNG_FORMAT_RGB;
  DecodedImage img;
  img.width = w;
  img.height = h;
  img.rgb.resize(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, img.rgb.data(), 0, nullptr)) {
    std::string msg = image.message;
    png_image_free(&image);
    return make_error("corrupt", "PNG data unreadable: " + msg, "data");
  }
  return img;
}

double psnr_rgb(std::span<const std::uint8_t> a, std::span<const std::uint8_t> b) {
  if (a.size() != b.size() || a.empty()) return 0.0;
  double se = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = static_cast<double>(a[i]) - static_cast<double>(b[i]);
    se += d * d;
  }
  if (se == 0) return std::numeric_limits<double>::infinity();
  const double mse = se / static_cast<double>(a.size());
  return 10.0 * std::log10(255.0 * 255.0 / mse);
}

}  // namespace grasplab::sim
