#include "grasplab/sim/segmentation.hpp"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include "grasplab/sim/depth_sensor.hpp"
#include "grasplab/sim/point_cloud_builder.hpp"
#include "tabletop_scene.hpp"

namespace grasplab::sim {
namespace {

struct Captured {
  PointCloud cloud;
  std::vector<std::uint16_t> labels;
  std::vector<std::uint16_t> objects;
};

Captured capture(int n_objects, std::uint32_t seed, bool noise) {
  Captured c;
  auto r = Renderer::create(640, 480);
  EXPECT_TRUE(r.ok());
  if (!r.ok()) return c;
  const testing::TabletopScene scene = testing::make_tabletop_scene(**r, n_objects, seed);
  RenderRequest req;
  req.intrinsics = kinect_intrinsics();
  req.world_from_camera = scene.camera;
  req.want_labels = true;
  RenderedView view;
  EXPECT_TRUE((*r)->render(req, scene.items, view).ok());
  if (noise) apply_depth_noise(view.depth_m, req.intrinsics, DepthNoiseModel{}, seed);
  c.cloud = depth_to_cloud(view, req.intrinsics, scene.camera, 1, &c.labels);
  // the table carries a label of its own; segmentation must not need it
  for (auto& l : c.labels)
    if (l == testing::kTableLabel) l = 0;
  c.objects = scene.object_labels;
  return c;
}

TEST(Segmentation, NoisyTabletopSceneGivesOneClusterPerObject) {
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    const Captured c = capture(10, seed, true);
    ASSERT_GT(c.cloud.size(), 100000u);
    SegmentationStats stats;
    auto result = segment_tabletop(c.cloud, c.labels, SegmentationParams{}, &stats);
    ASSERT_TRUE(result.ok()) << result.error().to_string();
    ASSERT_TRUE(stats.plane_found);
    EXPECT_NEAR(-stats.plane[3] / stats.plane[2], testing::kTableTopZ, 0.005);
    const auto& objects = *result;
    EXPECT_EQ(objects.size(), c.objects.size()) << "seed " << seed;
    std::set<int> seen;
    for (const SegmentedObject& o : objects) {
      EXPECT_GE(o.truth_fraction, 0.95) << "seed " << seed << " label " << o.truth_label;
      EXPECT_GT(o.truth_label, 0);
      EXPECT_TRUE(seen.insert(o.truth_label).second) << "label split into two clusters";
      EXPECT_EQ(o.cloud.frame, "base_link");
      EXPECT_GT(o.centroid.z, testing::kTableTopZ);
      EXPECT_GE(o.bounds.min[2], testing::kTableTopZ);
    }
    EXPECT_EQ(seen.size(), c.objects.size());
  }
}

TEST(Segmentation, LabelsNeverInfluenceTheClusters) {
  const Captured c = capture(6, 11, true);
  auto with = segment_tabletop(c.cloud, c.labels, SegmentationParams{});
  auto without = segment_tabletop(c.cloud, {}, SegmentationParams{});
  ASSERT_TRUE(with.ok() && without.ok());
  ASSERT_EQ(with->size(), without->size());
  for (std::size_t i = 0; i < with->size(); ++i) {
    EXPECT_EQ((*with)[i].cloud.size(), (*without)[i].cloud.size());
    EXPECT_EQ((*without)[i].truth_label, -1);
  }
}

TEST(Segmentation, ThinPhoneSizedObjectIsFoundOnNoisyDepth) {
  auto r = Renderer::create(640, 480);
  ASSERT_TRUE(r.ok());
  const int table = (*r)->add_mesh(testing::make_box(0.4, 0.75, 0.02, 140, 100, 60));
  const int phone = (*r)->add_mesh(testing::make_box(0.069, 0.0335, 0.006, 20, 20, 25));
  Eigen::Isometry3d phone_pose = testing::translation(0.8, 0.1, testing::kTableTopZ + 0.006);
  phone_pose.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const DrawItem items[] = {{table, testing::translation(0.9, 0, testing::kTableTopZ - 0.02), 0},
                            {phone, phone_pose, 6}};
  RenderRequest req;
  req.intrinsics = kinect_intrinsics();
  req.world_from_camera = look_at({0.05, 0.0, 1.45}, {0.9, 0.0, testing::kTableTopZ});
  req.want_labels = true;
  int found = 0;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    RenderedView view;
    ASSERT_TRUE((*r)->render(req, items, view).ok());
    apply_depth_noise(view.depth_m, req.intrinsics, DepthNoiseModel{}, seed);
    std::vector<std::uint16_t> labels;
    const PointCloud cloud =
        depth_to_cloud(view, req.intrinsics, req.world_from_camera, 2, &labels);
    auto objects = segment_tabletop(cloud, labels, SegmentationParams{});
    ASSERT_TRUE(objects.ok());
    // the phone and nothing else: table noise makes no clusters
    ASSERT_EQ(objects->size(), 1u) << "seed " << seed;
    EXPECT_EQ((*objects)[0].truth_label, 6);
    EXPECT_GE((*objects)[0].truth_fraction, 0.95);
    found += (*objects)[0].truth_label == 6;
  }
  EXPECT_EQ(found, 3);
}

TEST(Segmentation, HashGridAndPclKdTreeClusteringAgree) {
  const Captured c = capture(10, 21, true);
  SegmentationParams grid, kdtree;
  kdtree.cluster_method = ClusterMethod::kPclKdTree;
  auto a = segment_tabletop(c.cloud, c.labels, grid);
  auto b = segment_tabletop(c.cloud, c.labels, kdtree);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->size(), b->size());
  std::map<int, std::size_t> sizes_a, sizes_b;
  for (const auto& o : *a) sizes_a[o.truth_label] = o.cloud.size();
  for (const auto& o : *b) sizes_b[o.truth_label] = o.cloud.size();
  EXPECT_EQ(sizes_a, sizes_b);
}

TEST(Segmentation, TouchingObjectsMergeSeparatedOnesDoNot) {
  // boxes ~9 mm apart merge (tolerance 1.5 cm); ~34 mm apart they do not
  auto scene_with_gap = [](double gap) {
    PointCloud cloud;
    std::vector<std::uint16_t> labels;
    for (int i = 0; i < 160; ++i)
      for (int j = 0; j < 160; ++j) {
        cloud.points.push_back({0.6f + 0.004f * i, -0.32f + 0.004f * j, 0.72f, 100, 100, 100});
        labels.push_back(0);
      }
    for (int k = 0; k < 2; ++k) {
      const float x0 = 0.8f + static_cast<float>(k * (0.06 + gap));
      for (int i = 0; i < 15; ++i)
        for (int j = 0; j < 15; ++j)
          for (int h = 0; h < 15; ++h) {
            cloud.points.push_back({x0 + 0.004f * i, 0.004f * j, 0.735f + 0.004f * h, 200, 0, 0});
            labels.push_back(static_cast<std::uint16_t>(k + 1));
          }
    }
    return segment_tabletop(cloud, labels, SegmentationParams{});
  };
  auto near = scene_with_gap(0.005);
  auto far = scene_with_gap(0.03);
  ASSERT_TRUE(near.ok() && far.ok());
  EXPECT_EQ(near->size(), 1u);
  EXPECT_EQ(far->size(), 2u);
}

TEST(Segmentation, EmptySceneIsAnEmptyListAndBadInputIsAnError) {
  PointCloud empty;
  auto r = segment_tabletop(empty, {}, SegmentationParams{});
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->empty());

  PointCloud nan_cloud;
  nan_cloud.points.resize(10, ColoredPoint{1, 0, 1, 0, 0, 0});
  nan_cloud.points[7].y = NAN;
  auto e = segment_tabletop(nan_cloud, {}, SegmentationParams{});
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.error().code, "invalid_argument");
  EXPECT_EQ(e.error().field, "scene.points[7]");

  nan_cloud.points[7].y = 0;
  auto l = segment_tabletop(nan_cloud, std::vector<std::uint16_t>(3, 0), SegmentationParams{});
  ASSERT_FALSE(l.ok());
  EXPECT_EQ(l.error().field, "point_labels");

  SegmentationParams p;
  p.voxel_leaf_m = 0;
  EXPECT_EQ(segment_tabletop(nan_cloud, {}, p).error().field, "params.voxel_leaf_m");
  p = SegmentationParams{};
  p.cluster_tolerance_m = NAN;
  EXPECT_EQ(segment_tabletop(nan_cloud, {}, p).error().field, "params.cluster_tolerance_m");
  p = SegmentationParams{};
  p.crop_min.x = 5;
  EXPECT_FALSE(segment_tabletop(nan_cloud, {}, p).ok());
}

TEST(Segmentation, NoTableMeansNoObjects) {
  // a vertical wall only: no plane with its normal near +z
  PointCloud wall;
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j)
      wall.points.push_back({1.0f, -0.5f + 0.01f * i, 0.4f + 0.01f * j, 0, 0, 0});
  SegmentationStats stats;
  auto r = segment_tabletop(wall, {}, SegmentationParams{}, &stats);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->empty());
  EXPECT_FALSE(stats.plane_found);
}

}  // namespace
}  // namespace grasplab::sim
