#include "grasplab/core/point_cloud.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace grasplab {
namespace {

PointCloud three_points() {
  PointCloud c;
  c.frame = "base_link";
  c.points = {{0.1f, -0.2f, 0.75f, 255, 0, 10}, {0.f, 0.f, 0.f, 1, 2, 3}, {-1.5f, 2.f, 3.f, 9, 8, 7}};
  return c;
}

TEST(CloudBlob, RoundTripKeepsEveryPointAndFrame) {
  const PointCloud in = three_points();
  const std::vector<std::uint8_t> blob = encode_cloud_blob(in);
  EXPECT_EQ(blob.size(), 12u + 9u + 3u * 15u);
  Result<PointCloud> out = decode_cloud_blob(blob);
  ASSERT_TRUE(out.ok()) << out.error().to_string();
  EXPECT_EQ(out->frame, "base_link");
  ASSERT_EQ(out->size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_FLOAT_EQ(out->points[i].x, in.points[i].x);
    EXPECT_FLOAT_EQ(out->points[i].y, in.points[i].y);
    EXPECT_FLOAT_EQ(out->points[i].z, in.points[i].z);
    EXPECT_EQ(out->points[i].r, in.points[i].r);
    EXPECT_EQ(out->points[i].b, in.points[i].b);
  }
}

TEST(CloudBlob, TruncatedBlobIsCorrupt) {
  std::vector<std::uint8_t> blob = encode_cloud_blob(three_points());
  blob.pop_back();
  Result<PointCloud> out = decode_cloud_blob(blob);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.error().code, "corrupt");
}

TEST(CloudBlob, WrongMagicIsCorrupt) {
  std::vector<std::uint8_t> blob = encode_cloud_blob(three_points());
  blob[0] = 'X';
  EXPECT_FALSE(decode_cloud_blob(blob).ok());
}

TEST(CloudBlob, NonFiniteCoordinateIsRejected) {
  PointCloud c = three_points();
  c.points[1].y = std::numeric_limits<float>::quiet_NaN();
  Result<PointCloud> out = decode_cloud_blob(encode_cloud_blob(c));
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.error().message.find("point 1"), std::string::npos);
}

TEST(CloudBlob, OversizeCountIsRejectedBeforeAllocating) {
  std::vector<std::uint8_t> blob = encode_cloud_blob(three_points());
  blob[8] = 0xff; blob[9] = 0xff; blob[10] = 0xff; blob[11] = 0x7f;
  Result<PointCloud> out = decode_cloud_blob(blob);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.error().message.find("limit"), std::string::npos);
}

TEST(CloudBounds, SpansAllPoints) {
  CloudBounds b = cloud_bounds(three_points());
  EXPECT_FLOAT_EQ(b.min[0], -1.5f);
  EXPECT_FLOAT_EQ(b.max[2], 3.f);
}

}  // namespace
}  // namespace grasplab
