#include "grasplab/sim/point_cloud_builder.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tabletop_scene.hpp"

namespace grasplab::sim {
namespace {

using testing::make_box;
using testing::translation;

TEST(DepthToCloud, PointsLieOnTheRenderedSurfacesInBaseFrame) {
  auto r = Renderer::create(640, 480);
  ASSERT_TRUE(r.ok());
  const Eigen::Vector3d half(0.06, 0.04, 0.05);
  const int box = (*r)->add_mesh(make_box(half.x(), half.y(), half.z(), 30, 160, 220));
  const int table = (*r)->add_mesh(make_box(0.4, 0.6, 0.02, 150, 110, 70));
  Eigen::Isometry3d box_pose = translation(0.9, 0.1, 0.77);
  box_pose.linear() = Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const DrawItem items[] = {{box, box_pose, 5}, {table, translation(0.9, 0, 0.70), 9}};
  RenderRequest req;
  req.intrinsics = kinect_intrinsics();
  req.world_from_camera = look_at({0.05, 0, 1.4}, {0.9, 0, 0.72});
  req.want_labels = true;
  req.lighting.ambient = 1;
  req.lighting.diffuse = 0;
  RenderedView view;
  ASSERT_TRUE((*r)->render(req, items, view).ok());

  std::vector<std::uint16_t> labels;
  const PointCloud cloud = depth_to_cloud(view, req.intrinsics, req.world_from_camera, 1, &labels);
  ASSERT_EQ(cloud.frame, "base_link");
  ASSERT_EQ(labels.size(), cloud.size());
  int on_box = 0, on_table = 0;
  double worst_box = 0, worst_table = 0;
  const Eigen::Isometry3d mesh_from_base = box_pose.inverse();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const ColoredPoint& p = cloud.points[i];
    const Eigen::Vector3d pb(p.x, p.y, p.z);
    if (labels[i] == 5) {
      const Eigen::Vector3d q = mesh_from_base * pb;
      // distance to the box surface for a point on or near it
      const double d = (q.cwiseAbs() - half).maxCoeff();
      worst_box = std::max(worst_box, std::abs(d));
      EXPECT_EQ(p.b, 220);
      ++on_box;
    } else if (labels[i] == 9) {
      if (std::abs(p.z - 0.72) > 0.0011) {
        // a point on the table's front side face
        EXPECT_NEAR(p.x, 0.5, 0.0011);
      } else {
        worst_table = std::max(worst_table, std::abs(p.z - 0.72));
      }
      ++on_table;
    }
  }
  EXPECT_GT(on_box, 1000);
  EXPECT_GT(on_table, 50000);
  EXPECT_LT(worst_box, 0.001);
  EXPECT_LT(worst_table, 0.001);
}

TEST(DepthToCloud, StrideAndInvalidPixels) {
  RenderedView view;
  view.width = 4;
  view.height = 4;
  view.rgb.assign(48, 7);
  view.depth_m.assign(16, 1.0f);
  view.depth_m[0] = 0;
  view.depth_m[5] = NAN;
  CameraIntrinsics k = CameraIntrinsics::from_fov(4, 4, 1.0, 1.0, 0.1, 10);
  std::vector<std::uint16_t> labels;
  EXPECT_EQ(depth_to_cloud(view, k, Eigen::Isometry3d::Identity(), 1, &labels).size(), 14u);
  EXPECT_EQ(labels, std::vector<std::uint16_t>(14, 0));
  EXPECT_EQ(depth_to_cloud(view, k, Eigen::Isometry3d::Identity(), 2, nullptr).size(), 3u);
  EXPECT_EQ(depth_to_cloud(view, k, Eigen::Isometry3d::Identity(), 0, nullptr).size(), 14u);
  // sizes that do not match give an empty cloud
  k.width = 5;
  EXPECT_TRUE(depth_to_cloud(view, k, Eigen::Isometry3d::Identity(), 1, &labels).empty());
  EXPECT_TRUE(labels.empty());
}

}  // namespace
}  // namespace grasplab::sim
