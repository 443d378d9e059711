// Binary frames: round trips, quantisation, and a decoder that survives
// every truncation and random corruption with an error value.
#include "grasplab/live/binary_frames.hpp"

#include <random>

#include <gtest/gtest.h>

namespace grasplab::live {
namespace {

std::vector<std::uint8_t> fake_jpeg() {
  std::vector<std::uint8_t> j = {0xFF, 0xD8, 0xFF, 0xE0};
  for (int i = 0; i < 100; ++i) j.push_back(static_cast<std::uint8_t>(i));
  j.push_back(0xFF);
  j.push_back(0xD9);
  return j;
}

std::vector<FrameObject> objects(std::mt19937& rng, int count, int points) {
  std::uniform_real_distribution<float> d(-0.1f, 0.1f);
  std::vector<FrameObject> out;
  for (int i = 0; i < count; ++i) {
    FrameObject o;
    o.id = static_cast<std::uint16_t>(i + 1);
    o.origin = {0.5 + 0.1 * i, -0.2, 0.75};
    for (int k = 0; k < points; ++k) {
      ColoredPoint p;
      p.x = static_cast<float>(o.origin.x) + d(rng);
      p.y = static_cast<float>(o.origin.y) + d(rng);
      p.z = static_cast<float>(o.origin.z) + d(rng);
      p.r = static_cast<std::uint8_t>(k);
      p.g = static_cast<std::uint8_t>(i);
      p.b = 200;
      o.points.push_back(p);
    }
    out.push_back(std::move(o));
  }
  return out;
}

TEST(BinaryFrames, CameraFrameRoundTrip) {
  FrameHeader h;
  h.camera = 2;
  h.sequence = 77;
  h.sim_time = 12.5;
  h.scene_version = 1ull << 40;
  const std::vector<std::uint8_t> jpeg = fake_jpeg();
  const std::vector<std::uint8_t> f = encode_camera_frame(h, jpeg);
  ASSERT_EQ(f.size(), kFrameHeaderBytes + jpeg.size());
  // the documented layout, byte by byte
  EXPECT_EQ(std::string(f.begin(), f.begin() + 4), "GLBF");
  EXPECT_EQ(f[4], 1);
  EXPECT_EQ(f[5], 1);
  EXPECT_EQ(f[6], 2);
  EXPECT_EQ(f[8], 77);
  EXPECT_EQ(f[28], jpeg.size() & 0xFF);
  Result<FrameHeader> d = decode_frame_header(f);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_EQ(d->kind, FrameKind::kCameraJpeg);
  EXPECT_EQ(d->camera, 2);
  EXPECT_EQ(d->sequence, 77u);
  EXPECT_DOUBLE_EQ(d->sim_time, 12.5);
  EXPECT_EQ(d->scene_version, 1ull << 40);
  Result<std::span<const std::uint8_t>> p = decode_camera_frame(f);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(std::vector<std::uint8_t>(p->begin(), p->end()), jpeg);
}

TEST(BinaryFrames, CloudFrameRoundTripWithinAMillimetre) {
  std::mt19937 rng(3);
  const std::vector<FrameObject> objs = objects(rng, 3, 500);
  FrameHeader h;
  h.sequence = 5;
  const std::vector<std::uint8_t> f = encode_cloud_frame(h, objs);
  EXPECT_EQ(f.size(), kFrameHeaderBytes + 2 + 3 * (18 + 9 * 500));
  Result<std::vector<FrameObject>> d = decode_cloud_frame(f);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  ASSERT_EQ(d->size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ((*d)[i].id, objs[i].id);
    ASSERT_EQ((*d)[i].points.size(), 500u);
    for (std::size_t k = 0; k < 500; ++k) {
      const ColoredPoint& a = objs[i].points[k];
      const ColoredPoint& b = (*d)[i].points[k];
      EXPECT_NEAR(a.x, b.x, 0.0006);
      EXPECT_NEAR(a.y, b.y, 0.0006);
      EXPECT_NEAR(a.z, b.z, 0.0006);
      EXPECT_EQ(a.r, b.r);
      EXPECT_EQ(a.g, b.g);
      EXPECT_EQ(a.b, b.b);
    }
  }
  // an empty cloud frame is valid
  Result<std::vector<FrameObject>> e = decode_cloud_frame(encode_cloud_frame(h, {}));
  ASSERT_TRUE(e.ok());
  EXPECT_TRUE(e->empty());
}

// A participant's slow link gets a thinned cloud frame: every object kept,
// every k-th point (the same k for all), positions and colours unchanged,
// within the byte cap; a frame that fits comes back as it is.
TEST(BinaryFrames, ThinnedCloudFrameKeepsEveryObjectWithinTheCap) {
  std::mt19937 rng(5);
  std::vector<FrameObject> objs = objects(rng, 3, 900);
  objs[2].points.resize(40);  // a small object keeps a few points too
  FrameHeader h;
  h.sequence = 9;
  h.scene_version = 42;
  h.sim_time = 3.5;
  const std::vector<std::uint8_t> f = encode_cloud_frame(h, objs);
  const std::vector<FrameObject> full = decode_cloud_frame(f).value();
  const std::size_t cap = 8000;
  Result<std::vector<std::uint8_t>> t = thin_cloud_frame(f, cap);
  ASSERT_TRUE(t.ok()) << t.error().to_string();
  EXPECT_LE(t->size(), cap);
  EXPECT_GT(t->size(), cap / 2);  // not thinner than needed
  const FrameHeader th = decode_frame_header(*t).value();
  EXPECT_EQ(th.kind, FrameKind::kObjectClouds);
  EXPECT_EQ(th.sequence, 9u);
  EXPECT_EQ(th.scene_version, 42u);
  EXPECT_DOUBLE_EQ(th.sim_time, 3.5);
  const std::vector<FrameObject> thin = decode_cloud_frame(*t).value();
  ASSERT_EQ(thin.size(), 3u);
  const std::size_t k = (full[0].points.size() + thin[0].points.size() - 1) / thin[0].points.size();
  ASSERT_GT(k, 1u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(thin[i].id, full[i].id);
    EXPECT_EQ(thin[i].origin.x, full[i].origin.x);
    ASSERT_EQ(thin[i].points.size(), (full[i].points.size() + k - 1) / k) << "object " << i;
    for (std::size_t j = 0; j < thin[i].points.size(); ++j) {
      const ColoredPoint& a = full[i].points[j * k];
      const ColoredPoint& b = thin[i].points[j];
      EXPECT_EQ(a.x, b.x);
      EXPECT_EQ(a.y, b.y);
      EXPECT_EQ(a.z, b.z);
      EXPECT_EQ(a.r, b.r);
      EXPECT_EQ(a.b, b.b);
    }
  }
  EXPECT_EQ(thin_cloud_frame(f, f.size()).value(), f);  // fits: unchanged
  EXPECT_FALSE(thin_cloud_frame(std::vector<std::uint8_t>(10, 0), cap).ok());
}

TEST(BinaryFrames, EveryTruncationIsAnError) {
  std::mt19937 rng(4);
  const std::vector<std::uint8_t> cloud = encode_cloud_frame({}, objects(rng, 2, 20));
  for (std::size_t n = 0; n < cloud.size(); ++n) {
    std::span<const std::uint8_t> s(cloud.data(), n);
    Result<std::vector<FrameObject>> d = decode_cloud_frame(s);
    ASSERT_FALSE(d.ok()) << n;
    EXPECT_EQ(d.error().code, "corrupt");
  }
  const std::vector<std::uint8_t> cam = encode_camera_frame({}, fake_jpeg());
  for (std::size_t n = 0; n < cam.size(); ++n)
    EXPECT_FALSE(decode_camera_frame(std::span<const std::uint8_t>(cam.data(), n)).ok()) << n;
}

TEST(BinaryFrames, CorruptHeadersNameTheField) {
  const std::vector<std::uint8_t> good = encode_camera_frame({}, fake_jpeg());
  auto field_of = [&](std::size_t at, std::uint8_t v) {
    std::vector<std::uint8_t> f = good;
    f[at] = v;
    Result<FrameHeader> r = decode_frame_header(f);
    return r.ok() ? std::string("ok") : r.error().field;
  };
  EXPECT_EQ(field_of(0, 'X'), "magic");
  EXPECT_EQ(field_of(4, 2), "version");
  EXPECT_EQ(field_of(5, 9), "kind");
  EXPECT_EQ(field_of(6, 3), "camera");
  EXPECT_EQ(field_of(7, 1), "reserved");
  EXPECT_EQ(field_of(28, 0), "payload_length");
  std::vector<std::uint8_t> longer = good;
  longer.push_back(0);
  EXPECT_FALSE(decode_frame_header(longer).ok());
  // a camera frame is not a cloud frame
  EXPECT_EQ(decode_cloud_frame(good).error().field, "kind");
}

TEST(BinaryFrames, RandomCorruptionNeverCrashes) {
  std::mt19937 rng(5);
  const std::vector<std::uint8_t> cloud = encode_cloud_frame({}, objects(rng, 4, 50));
  std::uniform_int_distribution<std::size_t> pos(0, cloud.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  int rejected = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::vector<std::uint8_t> f = cloud;
    const int flips = 1 + trial % 4;
    for (int k = 0; k < flips; ++k) f[pos(rng)] = static_cast<std::uint8_t>(byte(rng));
    if (trial % 7 == 0) f.resize(pos(rng));
    Result<std::vector<FrameObject>> d = decode_cloud_frame(f);
    if (!d.ok()) {
      ++rejected;
      EXPECT_EQ(d.error().code, "corrupt");
    } else {
      for (const FrameObject& o : *d) EXPECT_LE(o.points.size(), kMaxCloudPoints);
    }
  }
  EXPECT_GT(rejected, 0);
  // a huge claimed point count is refused without allocating it
  std::vector<std::uint8_t> f = encode_cloud_frame({}, objects(rng, 1, 1));
  f[kFrameHeaderBytes + 4] = 0xFF;
  f[kFrameHeaderBytes + 5] = 0xFF;
  f[kFrameHeaderBytes + 6] = 0xFF;
  EXPECT_FALSE(decode_cloud_frame(f).ok());
}

}  // namespace
}  // namespace grasplab::live
