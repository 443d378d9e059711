#include "grasplab/sim/jpeg.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace grasplab::sim {
namespace {

std::vector<std::uint8_t> gradient_image(int w, int h) {
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      std::uint8_t* p = &rgb[(static_cast<std::size_t>(y) * w + x) * 3];
      p[0] = static_cast<std::uint8_t>(255.0 * x / w);
      p[1] = static_cast<std::uint8_t>(255.0 * y / h);
      p[2] = static_cast<std::uint8_t>(128 + 100 * std::sin(0.05 * (x + y)));
    }
  return rgb;
}

TEST(Jpeg, RoundTripKeepsTheImage) {
  const auto rgb = gradient_image(640, 480);
  JpegEncoder enc;
  auto jpg = enc.encode_rgb(rgb.data(), 640, 480, 75);
  ASSERT_TRUE(jpg.ok()) << jpg.error().to_string();
  EXPECT_LT(jpg->size(), rgb.size() / 10);  // it compresses
  auto dec = decode_jpeg(*jpg);
  ASSERT_TRUE(dec.ok()) << dec.error().to_string();
  EXPECT_EQ(dec->width, 640);
  EXPECT_EQ(dec->height, 480);
  EXPECT_GT(psnr_rgb(rgb, dec->rgb), 32.0);
  // higher quality, higher fidelity; the encoder is reusable
  auto hq = enc.encode_rgb(rgb.data(), 640, 480, 95);
  ASSERT_TRUE(hq.ok());
  auto dhq = decode_jpeg(*hq);
  ASSERT_TRUE(dhq.ok());
  EXPECT_GT(psnr_rgb(rgb, dhq->rgb), psnr_rgb(rgb, dec->rgb));
  EXPECT_GT(hq->size(), jpg->size());
}

TEST(Jpeg, BadArgumentsAreErrorsNamingTheField) {
  const auto rgb = gradient_image(8, 8);
  JpegEncoder enc;
  EXPECT_EQ(enc.encode_rgb(rgb.data(), 8, 8, 0).error().field, "quality");
  EXPECT_EQ(enc.encode_rgb(rgb.data(), 8, 8, 101).error().field, "quality");
  EXPECT_EQ(enc.encode_rgb(rgb.data(), 0, 8, 75).error().field, "width");
  EXPECT_EQ(enc.encode_rgb(rgb.data(), 8, 100000, 75).error().field, "height");
  EXPECT_EQ(enc.encode_rgb(nullptr, 8, 8, 75).error().code, "invalid_argument");
}

TEST(Jpeg, CorruptTruncatedAndOversizeInputsAreRejected) {
  const std::vector<std::uint8_t> junk = {1, 2, 3, 4, 5, 6, 7, 8};
  EXPECT_EQ(decode_jpeg(junk).error().code, "corrupt");
  EXPECT_EQ(decode_jpeg({}).error().code, "corrupt");
  const auto rgb = gradient_image(64, 64);
  JpegEncoder enc;
  auto jpg = enc.encode_rgb(rgb.data(), 64, 64, 80);
  ASSERT_TRUE(jpg.ok());
  std::vector<std::uint8_t> head(jpg->begin(), jpg->begin() + 20);
  EXPECT_FALSE(decode_jpeg(head).ok());
  auto limited = decode_jpeg(*jpg, 32);
  ASSERT_FALSE(limited.ok());
  EXPECT_EQ(limited.error().code, "out_of_range");
  EXPECT_EQ(decode_png(junk).error().code, "corrupt");
}

TEST(Jpeg, PsnrOfIdenticalAndMismatchedImages) {
  const auto a = gradient_image(4, 4);
  EXPECT_TRUE(std::isinf(psnr_rgb(a, a)));
  EXPECT_EQ(psnr_rgb(a, gradient_image(4, 5)), 0.0);
}

}  // namespace
}  // namespace grasplab::sim
