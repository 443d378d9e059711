// The PCD codec against PCL itself: PCL reads what we write, we read what
// PCL writes (binary, ascii, binary_compressed), plus malformed input.
#include "grasplab/core/pcd.hpp"

#include <gtest/gtest.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

namespace grasplab {
namespace {

PointCloud random_cloud(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(-0.5f, 0.5f);
  PointCloud c;
  c.frame = "base_link";
  c.points.resize(n);
  for (auto& p : c.points) {
    p.x = d(rng);
    p.y = d(rng);
    p.z = 0.7f + d(rng);
    p.r = static_cast<std::uint8_t>(rng());
    p.g = static_cast<std::uint8_t>(rng());
    p.b = static_cast<std::uint8_t>(rng());
  }
  return c;
}

class PcdTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("grasplab_pcd_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string read(const std::filesystem::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  }
  std::filesystem::path dir_;
};

TEST_F(PcdTest, PclLoadsWhatWeWrite) {
  const PointCloud c = random_cloud(3000, 1);
  const auto path = dir_ / "ours.pcd";
  std::ofstream(path, std::ios::binary) << encode_pcd_binary(c);
  pcl::PointCloud<pcl::PointXYZRGB> pc;
  ASSERT_EQ(pcl::io::loadPCDFile(path.string(), pc), 0);
  ASSERT_EQ(pc.size(), c.size());
  EXPECT_EQ(pc.height, 1u);
  for (std::size_t i : {std::size_t{0}, std::size_t{1234}, std::size_t{2999}}) {
    EXPECT_EQ(pc[i].x, c.points[i].x);
    EXPECT_EQ(pc[i].y, c.points[i].y);
    EXPECT_EQ(pc[i].z, c.points[i].z);
    EXPECT_EQ(pc[i].r, c.points[i].r);
    EXPECT_EQ(pc[i].g, c.points[i].g);
    EXPECT_EQ(pc[i].b, c.points[i].b);
  }
}

TEST_F(PcdTest, PclLoadsLabelsWeWrite) {
  const PointCloud c = random_cloud(100, 2);
  std::vector<std::uint32_t> labels(100);
  for (std::size_t i = 0; i < labels.size(); ++i) labels[i] = static_cast<std::uint32_t>(i % 7);
  const auto path = dir_ / "labels.pcd";
  std::ofstream(path, std::ios::binary) << encode_pcd_binary(c, &labels);
  pcl::PointCloud<pcl::PointXYZRGBL> pc;
  ASSERT_EQ(pcl::io::loadPCDFile(path.string(), pc), 0);
  ASSERT_EQ(pc.size(), 100u);
  EXPECT_EQ(pc[13].label, 6u);
  EXPECT_EQ(pc[13].g, c.points[13].g);
  // And we read them back.
  std::vector<std::uint32_t> back;
  auto ours = decode_pcd(read(path), &back);
  ASSERT_TRUE(ours.ok());
  EXPECT_EQ(back, labels);
}

TEST_F(PcdTest, WeReadWhatPclWritesInEveryMode) {
  pcl::PointCloud<pcl::PointXYZRGB> pc;
  std::mt19937 rng(3);
  for (int i = 0; i < 500; ++i) {
    pcl::PointXYZRGB p(static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()),
                       static_cast<std::uint8_t>(rng()));
    p.x = 0.001f * i;
    p.y = -0.002f * i;
    p.z = 1.0f + 0.0005f * i;
    pc.push_back(p);
  }
  const auto bin = dir_ / "bin.pcd", asc = dir_ / "asc.pcd", cmp = dir_ / "cmp.pcd";
  ASSERT_EQ(pcl::io::savePCDFileBinary(bin.string(), pc), 0);
  ASSERT_EQ(pcl::io::savePCDFileASCII(asc.string(), pc), 0);
  ASSERT_EQ(pcl::io::savePCDFileBinaryCompressed(cmp.string(), pc), 0);
  for (const auto& path : {bin, asc, cmp}) {
    SCOPED_TRACE(path.filename().string());
    auto c = decode_pcd(read(path));
    ASSERT_TRUE(c.ok()) << c.error().to_string();
    ASSERT_EQ(c->size(), pc.size());
    for (std::size_t i : {std::size_t{0}, std::size_t{77}, std::size_t{499}}) {
      EXPECT_NEAR(c->points[i].x, pc[i].x, 1e-6);
      EXPECT_NEAR(c->points[i].y, pc[i].y, 1e-6);
      EXPECT_NEAR(c->points[i].z, pc[i].z, 1e-6);
      EXPECT_EQ(c->points[i].r, pc[i].r);
      EXPECT_EQ(c->points[i].g, pc[i].g);
      EXPECT_EQ(c->points[i].b, pc[i].b);
    }
  }
}

TEST_F(PcdTest, OrganisedPclCloudDropsInvalidPoints) {
  pcl::PointCloud<pcl::PointXYZ> pc(4, 2);  // organised 4 x 2, all (0,0,0)
  pc(1, 0).x = std::numeric_limits<float>::quiet_NaN();
  pc(2, 1).z = 2.5f;
  const auto path = dir_ / "org.pcd";
  ASSERT_EQ(pcl::io::savePCDFileBinary(path.string(), pc), 0);
  auto c = decode_pcd(read(path));
  ASSERT_TRUE(c.ok()) << c.error().to_string();
  EXPECT_EQ(c->size(), 7u);         // NaN point dropped, no colour -> black
  EXPECT_EQ(c->points[5].z, 2.5f);  // pc(2, 1) is index 6, one earlier point dropped
}

TEST(PcdCodecTest, RoundTripKeepsFrameAndColours) {
  PointCloud c = random_cloud(50, 4);
  c.frame = "model";
  auto back = decode_pcd(encode_pcd_binary(c));
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->frame, "model");
  ASSERT_EQ(back->size(), 50u);
  EXPECT_EQ(back->points[49].b, c.points[49].b);
  EXPECT_EQ(back->points[49].x, c.points[49].x);
}

TEST(PcdCodecTest, MalformedFilesAreErrorsNotCrashes) {
  const std::string good = encode_pcd_binary(random_cloud(10, 5));
  EXPECT_EQ(decode_pcd("").error().code, "corrupt");
  EXPECT_EQ(decode_pcd("VERSION 0.7\nFIELDS x y z\n").error().code, "corrupt");
  // truncated binary data
  EXPECT_EQ(decode_pcd(good.substr(0, good.size() - 1)).error().code, "corrupt");
  // header sizes disagree
  std::string bad = good;
  bad.replace(bad.find("POINTS 10"), 9, "POINTS 11");
  EXPECT_EQ(decode_pcd(bad).error().code, "corrupt");
  // too many points
  EXPECT_EQ(decode_pcd("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 999999999\nHEIGHT 1\n"
                       "DATA binary\n")
                .error()
                .code,
            "out_of_range");
  // missing z, wrong type, unknown mode, garbage ascii
  EXPECT_EQ(decode_pcd("FIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 0\nDATA ascii\n").error().code,
            "corrupt");
  EXPECT_EQ(decode_pcd("FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 0\nDATA ascii\n").error().code,
            "corrupt");
  EXPECT_EQ(decode_pcd("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 0\nDATA lzma\n").error().code,
            "corrupt");
  EXPECT_EQ(decode_pcd("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 zz\n")
                .error()
                .code,
            "corrupt");
  // A header without end is bounded.
  EXPECT_EQ(decode_pcd(std::string(kMaxPcdHeaderBytes + 10, '#')).error().code, "corrupt");
  std::string endless;
  while (endless.size() < kMaxPcdHeaderBytes + 100) endless += "VERSION 0.7\n";
  EXPECT_EQ(decode_pcd(endless).error().code, "out_of_range");
  // Corrupt compressed payload.
  std::string cmp =
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nDATA binary_compressed\n";
  cmp += std::string("\x05\x00\x00\x00\x18\x00\x00\x00\xff\xff\xff\xff\xff", 13);
  EXPECT_EQ(decode_pcd(cmp).error().code, "corrupt");
}

}  // namespace
}  // namespace grasplab
