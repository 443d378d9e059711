// The simulated sensors seen through the Environment: real OSMesa pixels,
// real noisy depth, real PCL segmentation.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/sim/jpeg.hpp"
#include "grasplab/sim/object_catalog.hpp"

namespace grasplab::sim {
namespace {

std::unique_ptr<Environment> make_env(std::uint64_t seed) {
  EnvironmentConfig c;
  c.seed = seed;
  Result<std::unique_ptr<Environment>> env = Environment::create(c);
  EXPECT_TRUE(env.ok()) << (env.ok() ? "" : env.error().to_string());
  return env.ok() ? std::move(env.value()) : nullptr;
}

// Each object's centre, projected with the head camera model, lands on
// pixels the renderer labelled with that object.
TEST(Sensors, ObjectsAppearWhereTheCameraModelProjectsThem) {
  auto env = make_env(7);
  ASSERT_TRUE(env);
  Result<const CameraFrame*> f = env->render(CameraId::kHead, true, true);
  ASSERT_TRUE(f.ok()) << f.error().to_string();
  const CameraFrame& frame = **f;
  ASSERT_EQ(frame.view.width, 640);
  ASSERT_EQ(frame.view.height, 480);
  const Eigen::Isometry3d cam = to_isometry(frame.camera_pose);
  int seen = 0;
  for (const ObjectState& o : env->objects()) {
    const ObjectExtent e = object_extent(env->config().objects[o.truth_label - 1]);
    const Eigen::Vector3d centre_obj(0.5 * (e.min.x + e.max.x), 0.5 * (e.min.y + e.max.y),
                                     0.5 * (e.min.z + e.max.z));
    const Eigen::Vector3d centre = to_isometry(o.pose) * centre_obj;
    const std::optional<Eigen::Vector2d> px = project_world(frame.intrinsics, cam, centre);
    ASSERT_TRUE(px.has_value()) << o.name << " is behind the head camera";
    int hits = 0;
    for (int dv = -6; dv <= 6; ++dv)
      for (int du = -6; du <= 6; ++du) {
        const int u = int(px->x()) + du, v = int(px->y()) + dv;
        if (u < 0 || v < 0 || u >= frame.view.width || v >= frame.view.height) continue;
        hits += frame.view.labels[v * frame.view.width + u] == o.truth_label;
      }
    EXPECT_GT(hits, 0) << o.name << " not at its projected pixel " << px->transpose();
    seen += hits > 0;
  }
  EXPECT_GE(seen, 9);
}

TEST(Sensors, FreshSceneSegmentsIntoTenClustersWithTheirTrueObjects) {
  auto env = make_env(7);
  ASSERT_TRUE(env);
  Result<std::vector<ObjectCluster>> clusters = env->segment_objects();
  ASSERT_TRUE(clusters.ok()) << clusters.error().to_string();
  std::set<std::string> found;
  std::map<std::string, Eigen::Vector3d> truth;
  for (const ObjectState& o : env->objects()) truth[o.name] = to_eigen(o.pose.position);
  for (const ObjectCluster& c : *clusters) {
    std::printf("cluster %-8s %5zu points, %.3f of them its own\n", c.truth_object.c_str(),
                c.segment.cloud.size(), c.segment.truth_fraction);
    EXPECT_GE(c.segment.truth_fraction, 0.95) << c.truth_object;
    EXPECT_GE(c.segment.cloud.size(), 30u);
    EXPECT_EQ(c.segment.cloud.frame, "base_link");
    found.insert(c.truth_object);
    // the cluster sits where the object is (object frames are at the base)
    const Eigen::Vector3d t = truth[c.truth_object];
    EXPECT_LT(std::hypot(c.segment.centroid.x - t.x(), c.segment.centroid.y - t.y()), 0.12)
        << c.truth_object;
    EXPECT_GT(c.segment.bounds.min[2], env->config().table.top_z - 0.005) << c.truth_object;
  }
  EXPECT_EQ(clusters->size(), 10u);
  EXPECT_EQ(found.size(), 10u);
}

TEST(Sensors, HeadCloudIsNoisyButOnTheSurfaces) {
  auto env = make_env(3);
  ASSERT_TRUE(env);
  std::vector<std::uint16_t> labels;
  Result<PointCloud> cloud = env->head_cloud(&labels);
  ASSERT_TRUE(cloud.ok());
  ASSERT_EQ(labels.size(), cloud->size());
  // table points: at the table height within the Kinect noise at ~1 m
  // (sigma ~ 1.6 mm, quantisation ~ 3 mm) and no robot points left
  int table_points = 0, near_plane = 0;
  for (std::size_t i = 0; i < cloud->size(); ++i) {
    EXPECT_NE(labels[i], 0xffff);
    const ColoredPoint& p = cloud->points[i];
    if (labels[i] == 0 && env->config().table.over_table(p.x, p.y) && p.z > 0.6 && p.z < 0.8) {
      ++table_points;
      near_plane += std::abs(p.z - env->config().table.top_z) < 0.012;
    }
  }
  ASSERT_GT(table_points, 10000);
  EXPECT_GT(near_plane, table_points * 0.97);
  // and the noise is real: two captures differ
  Result<PointCloud> again = env->head_cloud();
  ASSERT_TRUE(again.ok());
  int differ = 0;
  const std::size_t n = std::min(again->size(), cloud->size());
  for (std::size_t i = 0; i < n; i += 97) differ += again->points[i].z != cloud->points[i].z;
  EXPECT_GT(differ, 10);
}

TEST(Sensors, ForearmCameraFollowsTheArm) {
  auto env = make_env(2);
  ASSERT_TRUE(env);
  Result<std::vector<std::uint8_t>> a = env->render_jpeg(CameraId::kRightForearm, 75);
  ASSERT_TRUE(a.ok());
  Pose p;
  p.position = {0.6, -0.3, 0.95};
  p.orientation = from_eigen(Eigen::Quaterniond(Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitY())));
  ASSERT_TRUE(env->set_gripper_target(Arm::kRight, p).ok());
  env->step(3.0);
  Result<std::vector<std::uint8_t>> b = env->render_jpeg(CameraId::kRightForearm, 75);
  ASSERT_TRUE(b.ok());
  Result<DecodedImage> da = decode_jpeg(*a), db = decode_jpeg(*b);
  ASSERT_TRUE(da.ok() && db.ok());
  EXPECT_EQ(da->width, 640);
  EXPECT_EQ(da->height, 480);
  EXPECT_LT(psnr_rgb(da->rgb, db->rgb), 25.0);  // a clearly different view
}

TEST(Sensors, HeadImageChangesWhenTheHeadMovesAndOnlyThen) {
  auto env = make_env(2);
  ASSERT_TRUE(env);
  Result<std::vector<std::uint8_t>> a = env->render_jpeg(CameraId::kHead, 90);
  Result<std::vector<std::uint8_t>> same = env->render_jpeg(CameraId::kHead, 90);
  ASSERT_TRUE(a.ok() && same.ok());
  EXPECT_EQ(*a, *same);  // nothing moved: the very same picture
  env->step_head(2, 0);
  Result<std::vector<std::uint8_t>> panned = env->render_jpeg(CameraId::kHead, 90);
  ASSERT_TRUE(a.ok() && same.ok() && panned.ok());
  Result<DecodedImage> da = decode_jpeg(*a), ds = decode_jpeg(*same), dp = decode_jpeg(*panned);
  ASSERT_TRUE(da.ok() && ds.ok() && dp.ok());
  EXPECT_LT(psnr_rgb(da->rgb, dp->rgb), 25.0);
}

}  // namespace
}  // namespace grasplab::sim
