// Renders real pixels with OSMesa and checks them against the camera model.
#include "grasplab/sim/renderer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "test_shapes.hpp"

namespace grasplab::sim {
namespace {

using testing::make_box;
using testing::make_checker_quad;
using testing::translation;

std::unique_ptr<Renderer> make_renderer(int w = 640, int h = 480) {
  auto r = Renderer::create(w, h);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().to_string());
  return r.ok() ? std::move(r.value()) : nullptr;
}

// Flat, unlit colours so the expected pixel values are exact.
RenderRequest flat_request(const Eigen::Isometry3d& cam) {
  RenderRequest req;
  req.intrinsics = kinect_intrinsics();
  req.world_from_camera = cam;
  req.lighting.ambient = 1.0f;
  req.lighting.diffuse = 0.0f;
  return req;
}

const std::uint8_t* px(const RenderedView& v, int u, int row) {
  return &v.rgb[(static_cast<std::size_t>(row) * v.width + u) * 3];
}

TEST(Renderer, BoxAppearsWhereTheCameraModelProjectsItWithItsColourAndDepth) {
  auto r = make_renderer();
  ASSERT_TRUE(r);
  const int box = r->add_mesh(make_box(0.1, 0.1, 0.1, 200, 40, 30));
  ASSERT_GE(box, 0);
  const Eigen::Isometry3d cam = look_at({0, 0, 1}, {1, 0, 1});
  RenderRequest req = flat_request(cam);
  req.want_labels = true;
  const DrawItem item{box, translation(1.5, 0, 1), 7};
  RenderedView view;
  ASSERT_TRUE(r->render(req, {&item, 1}, view).ok());
  ASSERT_EQ(view.width, 640);
  ASSERT_EQ(view.height, 480);
  ASSERT_EQ(view.depth_m.size(), 640u * 480u);

  // the front face spans world y, z in [-0.1, 0.1] x [0.9, 1.1] at x = 1.4
  const CameraIntrinsics& k = req.intrinsics;
  auto tl = project_world(k, cam, {1.4, 0.1, 1.1});
  auto br = project_world(k, cam, {1.4, -0.1, 0.9});
  ASSERT_TRUE(tl && br);
  int inside = 0, outside = 0;
  for (int v = 0; v < 480; v += 3) {
    for (int u = 0; u < 640; u += 3) {
      const bool in = u > tl->x() + 1 && u < br->x() - 1 && v > tl->y() + 1 && v < br->y() - 1;
      const bool out = u < tl->x() - 1 || u > br->x() + 1 || v < tl->y() - 1 || v > br->y() + 1;
      const std::size_t i = static_cast<std::size_t>(v) * 640 + u;
      if (in) {
        ++inside;
        EXPECT_NEAR(px(view, u, v)[0], 200, 1);
        EXPECT_NEAR(px(view, u, v)[1], 40, 1);
        EXPECT_NEAR(px(view, u, v)[2], 30, 1);
        EXPECT_NEAR(view.depth_m[i], 1.4, 0.001) << u << "," << v;
        EXPECT_EQ(view.labels[i], 7);
      } else if (out) {
        ++outside;
        EXPECT_EQ(px(view, u, v)[0], 200);  // light grey background
        EXPECT_EQ(px(view, u, v)[1], 200);
        EXPECT_EQ(view.depth_m[i], 0.0f);
        EXPECT_EQ(view.labels[i], 0);
      }
      if (::testing::Test::HasFailure()) return;
    }
  }
  // about 0.2 m at 1.4 m: ~75 pixels a side
  EXPECT_NEAR(br->x() - tl->x(), 0.2 * k.fx / 1.4, 0.5);
  EXPECT_GT(inside, 400);
  EXPECT_GT(outside, 20000);
}

TEST(Renderer, DepthOfATiltedTableMatchesRayIntersectionWithin1mm) {
  auto r = make_renderer();
  ASSERT_TRUE(r);
  const int table = r->add_mesh(make_box(0.6, 0.8, 0.02, 150, 110, 70));
  const Eigen::Vector3d eye(0, 0, 1.4);
  const Eigen::Isometry3d cam = look_at(eye, {1.0, 0.1, 0.7});
  RenderRequest req = flat_request(cam);
  req.want_labels = true;
  const DrawItem item{table, translation(1.0, 0, 0.68), 3};  // top face at z = 0.70
  RenderedView view;
  ASSERT_TRUE(r->render(req, {&item, 1}, view).ok());
  const CameraIntrinsics& k = req.intrinsics;
  int checked = 0;
  double worst = 0;
  for (int v = 0; v < 480; v += 4)
    for (int u = 0; u < 640; u += 4) {
      const std::size_t i = static_cast<std::size_t>(v) * 640 + u;
      if (view.labels[i] != 3) continue;
      const Eigen::Vector3d ray =
          cam.linear() * Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1);
      const double t = (0.70 - eye.z()) / ray.z();
      const Eigen::Vector3d hit = eye + t * ray;
      if (std::abs(hit.x() - 1.0) > 0.58 || std::abs(hit.y()) > 0.78) continue;  // near the edges
      worst = std::max(worst, std::abs(view.depth_m[i] - t));
      ++checked;
    }
  EXPECT_GT(checked, 3000);
  EXPECT_LT(worst, 0.001);
}

TEST(Renderer, TexturedQuadShowsTheTextureTheRightWayUp) {
  auto r = make_renderer();
  ASSERT_TRUE(r);
  const int quad = r->add_mesh(make_checker_quad(0.4));
  ASSERT_GE(quad, 0);
  const Eigen::Isometry3d cam = look_at({0, 0, 1}, {1, 0, 1});
  // quad local x -> world -y (image right), local y -> world +z (image up)
  Eigen::Isometry3d pose = translation(1.0, 0, 1.0);
  pose.linear().col(0) = Eigen::Vector3d(0, -1, 0);
  pose.linear().col(1) = Eigen::Vector3d(0, 0, 1);
  pose.linear().col(2) = Eigen::Vector3d(-1, 0, 0);
  const DrawItem item{quad, pose, 1};
  RenderedView view;
  ASSERT_TRUE(r->render(flat_request(cam), {&item, 1}, view).ok());
  const CameraIntrinsics k = kinect_intrinsics();
  auto at = [&](double wy, double wz) {
    auto p = project_world(k, cam, {1.0, wy, wz});
    return px(view, static_cast<int>(std::lround(p->x())), static_cast<int>(std::lround(p->y())));
  };
  const std::uint8_t* tl = at(0.1, 1.1);
  const std::uint8_t* tr = at(-0.1, 1.1);
  const std::uint8_t* bl = at(0.1, 0.9);
  const std::uint8_t* br = at(-0.1, 0.9);
  EXPECT_GT(tl[0], 240);
  EXPECT_LT(tl[1], 15);
  EXPECT_LT(tl[2], 15);  // red
  EXPECT_LT(tr[0], 15);
  EXPECT_GT(tr[1], 240);
  EXPECT_LT(tr[2], 15);  // green
  EXPECT_LT(bl[0], 15);
  EXPECT_LT(bl[1], 15);
  EXPECT_GT(bl[2], 240);  // blue
  EXPECT_GT(br[0], 240);
  EXPECT_GT(br[1], 240);
  EXPECT_LT(br[2], 15);  // yellow
}

TEST(Renderer, DirectionalLightMakesFacesTowardTheLightBrighter) {
  auto r = make_renderer();
  ASSERT_TRUE(r);
  const int box = r->add_mesh(make_box(0.1, 0.1, 0.1, 100, 100, 220));
  // camera above and in front: sees the top face and the front face
  const Eigen::Isometry3d cam = look_at({0.6, 0, 1.6}, {1.5, 0, 1.0});
  RenderRequest req;
  req.intrinsics = kinect_intrinsics();
  req.world_from_camera = cam;
  req.lighting.direction_world = {0, 0, -1};  // straight down
  const DrawItem item{box, translation(1.5, 0, 1.0), 1};
  RenderedView view;
  ASSERT_TRUE(r->render(req, {&item, 1}, view).ok());
  const CameraIntrinsics& k = req.intrinsics;
  auto top = project_world(k, cam, {1.5, 0, 1.1});
  auto front = project_world(k, cam, {1.4, 0, 1.0});
  const std::uint8_t* pt = px(view, static_cast<int>(top->x()), static_cast<int>(top->y()));
  const std::uint8_t* pf = px(view, static_cast<int>(front->x()), static_cast<int>(front->y()));
  // top: albedo * (0.45 + 0.6) clamped; front: albedo * 0.45
  EXPECT_NEAR(pt[0], 105, 2);
  EXPECT_NEAR(pt[2], 231, 2);
  EXPECT_NEAR(pf[0], 45, 2);
  EXPECT_NEAR(pf[2], 99, 2);
  // blue stays the dominant channel: colours stay recognisable
  EXPECT_GT(pf[2], pf[0] * 2);
}

TEST(Renderer, NearerObjectHidesFartherOneInColourDepthAndLabels) {
  auto r = make_renderer();
  ASSERT_TRUE(r);
  const int a = r->add_mesh(make_box(0.05, 0.05, 0.05, 255, 0, 0));
  const int b = r->add_mesh(make_box(0.2, 0.2, 0.2, 0, 255, 0));
  const Eigen::Isometry3d cam = look_at({0, 0, 1}, {1, 0, 1});
  RenderRequest req = flat_request(cam);
  req.want_labels = true;
  const DrawItem items[] = {{b, translation(2.0, 0, 1), 2}, {a, translation(1.0, 0, 1), 1}};
  RenderedView view;
  ASSERT_TRUE(r->render(req, items, view).ok());
  const int c = 320 * 1 + 0;
  (void)c;
  const std::size_t centre = 240 * 640 + 320;
  EXPECT_EQ(view.labels[centre], 1);
  EXPECT_NEAR(view.depth_m[centre], 0.95, 0.001);
  EXPECT_EQ(view.rgb[centre * 3], 255);
  const std::size_t side = 240 * 640 + 320 + 60;  // beside the small box, on the big one
  EXPECT_EQ(view.labels[side], 2);
  EXPECT_NEAR(view.depth_m[side], 1.8, 0.001);
  EXPECT_EQ(view.rgb[side * 3 + 1], 255);
}

TEST(Renderer, SmallerImagesAndRepeatedRendersReuseTheContext) {
  auto r = make_renderer();
  ASSERT_TRUE(r);
  const int box = r->add_mesh(make_box(0.1, 0.1, 0.1, 10, 200, 10));
  const DrawItem item{box, translation(1.5, 0, 1), 1};
  RenderRequest req = flat_request(look_at({0, 0, 1}, {1, 0, 1}));
  req.intrinsics = CameraIntrinsics::from_fov(160, 120, 1.0, 0.78, 0.1, 10);
  RenderedView view;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(r->render(req, {&item, 1}, view).ok());
    EXPECT_EQ(view.rgb.size(), 160u * 120u * 3);
    EXPECT_EQ(view.rgb[(60 * 160 + 80) * 3 + 1], 200);
  }
  req.intrinsics = kinect_intrinsics();
  ASSERT_TRUE(r->render(req, {&item, 1}, view).ok());
  EXPECT_EQ(view.rgb[(240 * 640 + 320) * 3 + 1], 200);
}

TEST(Renderer, TwoRenderersOnTwoThreadsGiveTheSameImagesAsOneThread) {
  const Eigen::Isometry3d cam = look_at({0, 0, 1.3}, {1, 0, 0.8});
  auto scene_for = [](Renderer& r, int which, std::vector<DrawItem>& items) {
    const int box =
        r.add_mesh(make_box(0.05 + 0.02 * which, 0.05, 0.08, 50, 100 + 50 * which, 200));
    const int floor = r.add_mesh(make_box(0.5, 0.5, 0.01, 120, 120, 120));
    items = {{box, translation(1.0, 0.1 * which, 0.8), 1}, {floor, translation(1.0, 0, 0.71), 2}};
  };
  std::vector<RenderedView> reference(2);
  for (int which = 0; which < 2; ++which) {
    auto r = make_renderer();
    ASSERT_TRUE(r);
    std::vector<DrawItem> items;
    scene_for(*r, which, items);
    RenderRequest req = flat_request(cam);
    req.want_labels = true;
    ASSERT_TRUE(r->render(req, items, reference[which]).ok());
  }
  ASSERT_NE(reference[0].rgb, reference[1].rgb);
  int mismatches[2] = {0, 0};
  std::vector<std::thread> threads;
  for (int which = 0; which < 2; ++which) {
    threads.emplace_back([&, which] {
      auto created = Renderer::create(640, 480);
      if (!created) {
        mismatches[which] = -1;
        return;
      }
      Renderer& r = **created;
      std::vector<DrawItem> items;
      scene_for(r, which, items);
      RenderRequest req = flat_request(cam);
      req.want_labels = true;
      RenderedView view;
      for (int i = 0; i < 15; ++i) {
        if (!r.render(req, items, view).ok() || view.rgb != reference[which].rgb ||
            view.depth_m != reference[which].depth_m || view.labels != reference[which].labels)
          ++mismatches[which];
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(mismatches[0], 0);
  EXPECT_EQ(mismatches[1], 0);
}

TEST(Renderer, BadRequestsAndMeshesAreRejected) {
  EXPECT_FALSE(Renderer::create(0, 480).ok());
  EXPECT_EQ(Renderer::create(640, 100000).error().field, "max_height");
  auto r = make_renderer(320, 240);
  ASSERT_TRUE(r);
  RenderRequest req;
  req.intrinsics = kinect_intrinsics();  // 640x480 > 320x240
  RenderedView view;
  Status s = r->render(req, {}, view);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, "invalid_argument");
  EXPECT_EQ(s.error().field, "intrinsics");
  req.intrinsics = CameraIntrinsics::from_fov(320, 240, 1.0, 0.8, 0.3, 6);
  req.world_from_camera.translation().x() = NAN;
  EXPECT_EQ(r->render(req, {}, view).error().field, "world_from_camera");

  Mesh broken = make_box(0.1, 0.1, 0.1, 1, 2, 3);
  broken.indices.back() = 1000;
  EXPECT_EQ(r->add_mesh(broken), -1);
  EXPECT_EQ(r->add_mesh(Mesh{}), -1);
  Mesh untextured_uv = make_checker_quad(0.2);
  untextured_uv.texcoords.pop_back();
  EXPECT_EQ(r->add_mesh(untextured_uv), -1);

  // unknown mesh ids and NaN poses are skipped, not drawn, not fatal
  req.world_from_camera = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d nan_pose = Eigen::Isometry3d::Identity();
  nan_pose(0, 0) = NAN;
  const DrawItem items[] = {{12345, Eigen::Isometry3d::Identity(), 1}, {0, nan_pose, 1}};
  EXPECT_TRUE(r->render(req, items, view).ok());
  EXPECT_EQ(r->skipped_items(), 2u);

  // remove_mesh frees it; rendering it is then skipped
  const int box = r->add_mesh(make_box(0.1, 0.1, 0.1, 1, 2, 3));
  ASSERT_GE(box, 0);
  EXPECT_EQ(r->mesh_count(), 1u);
  r->remove_mesh(box);
  r->remove_mesh(box);
  EXPECT_EQ(r->mesh_count(), 0u);
}

TEST(Renderer, MeshWithoutNormalsGetsComputedOnes) {
  auto r = make_renderer();
  ASSERT_TRUE(r);
  Mesh m = make_box(0.1, 0.1, 0.1, 100, 100, 100);
  m.normals.clear();
  const int id = r->add_mesh(m);
  ASSERT_GE(id, 0);
  RenderRequest req;
  req.intrinsics = kinect_intrinsics();
  req.world_from_camera = look_at({0, 0, 1}, {1, 0, 1});
  req.lighting.direction_world = {1, 0, 0};  // towards +x: lights the face looking at the camera
  const DrawItem item{id, translation(1.5, 0, 1), 1};
  RenderedView view;
  ASSERT_TRUE(r->render(req, {&item, 1}, view).ok());
  EXPECT_NEAR(view.rgb[(240 * 640 + 320) * 3], 105, 2);  // 100 * (0.45 + 0.6): lit, not black
}

}  // namespace
}  // namespace grasplab::sim
