// Algorithm 1 on seeded synthetic views: views of one object merge into one
// model, dissimilar faces stay apart, grasps follow every merge transform.
#include "grasplab/learning/model_builder.hpp"

#include <gtest/gtest.h>

#include <map>
#include <random>

#include "grasplab/learning/synthetic.hpp"

namespace grasplab::learning {
namespace {

struct Scene {
  std::vector<View> views;
  std::map<std::int64_t, Eigen::Isometry3d> pose;  // object -> base_link per view
};

// `count` views of `obj` at yaws within +-spread of a common yaw.
Scene views_of(const SyntheticObject& obj, int count, double spread, std::uint64_t seed,
               std::int64_t first_id, const Eigen::Isometry3d& grasp_in_object) {
  Scene s;
  ViewParams vp;
  vp.spacing = 0.006;
  std::mt19937_64 rng(seed);
  const Eigen::Isometry3d base = random_table_pose(obj, vp, rng);
  std::uniform_real_distribution<double> yaw(-spread, spread), dxy(-0.08, 0.08);
  for (int i = 0; i < count; ++i) {
    Eigen::Isometry3d p = base;
    p.linear() =
        Eigen::AngleAxisd(yaw(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix() * base.linear();
    p.translation() += Eigen::Vector3d(dxy(rng), dxy(rng), 0);
    View v;
    v.id = first_id + i;
    v.label = obj.name;
    v.cloud = render_view(obj, p, vp, rng).cloud;
    v.grasps = {p * grasp_in_object};
    s.pose[v.id] = p;
    s.views.push_back(std::move(v));
  }
  return s;
}

const SyntheticObject& named(const std::string& n) {
  static const auto objs = default_objects();
  for (const auto& o : objs)
    if (o.name == n) return o;
  return objs[0];
}

Eigen::Isometry3d top_grasp() {
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.translation() = Eigen::Vector3d(0, 0, 0.25);
  g.linear() << 0, 0, 1, 0, 1, 0, -1, 0, 0;  // x (approach) down
  return g;
}

TEST(ModelBuilder, MergesViewsOfOneObjectIntoOneModel) {
  const auto scene = views_of(named("cereal_box"), 6, 0.5, 17, 100, top_grasp());
  BuildStats st;
  auto models = build_models(scene.views, threshold_decision(), BuildParams{}, &st);
  ASSERT_TRUE(models.ok()) << models.error().to_string();
  ASSERT_EQ(models->size(), 1u) << "registrations " << st.registrations << " edges "
                                << st.edges_accepted;
  const ObjectModel& m = models->front();
  EXPECT_EQ(m.member_views.size(), 6u);
  EXPECT_EQ(st.merges, 5);
  EXPECT_EQ(m.label, "cereal_box");
  // every member's view -> model transform matches the truth
  const std::int64_t frame_view = m.member_views.front();
  EXPECT_TRUE(m.view_to_model.front().isApprox(Eigen::Isometry3d::Identity()));
  for (std::size_t i = 0; i < m.member_views.size(); ++i) {
    const Eigen::Isometry3d truth =
        scene.pose.at(frame_view) * scene.pose.at(m.member_views[i]).inverse();
    const Eigen::Vector3d c(0.65, 0.0, 0.86);  // a point on the object
    EXPECT_LT((m.view_to_model[i] * c - truth * c).norm(), 0.015) << "view " << m.member_views[i];
  }
}

TEST(ModelBuilder, GraspsFollowTheirTransformsExactly) {
  const auto scene = views_of(named("bracket"), 5, 0.5, 5, 1, top_grasp());
  auto models = build_models(scene.views, threshold_decision());
  ASSERT_TRUE(models.ok());
  std::map<std::int64_t, const View*> by_id;
  for (const auto& v : scene.views) by_id[v.id] = &v;
  int checked = 0;
  for (const auto& m : *models) {
    ASSERT_EQ(m.grasps.size(), m.member_views.size());
    for (const auto& g : m.grasps) {
      const auto it = std::find(m.member_views.begin(), m.member_views.end(), g.source_view);
      ASSERT_NE(it, m.member_views.end());
      const auto k = static_cast<std::size_t>(it - m.member_views.begin());
      // exact composition: model grasp = view_to_model * demonstrated grasp
      const Eigen::Isometry3d expect = m.view_to_model[k] * by_id.at(g.source_view)->grasps[0];
      EXPECT_LT((g.pose_in_model.matrix() - expect.matrix()).cwiseAbs().maxCoeff(), 1e-9);
      // and numerically close to the truth (same grasp on the object)
      const Eigen::Isometry3d truth = scene.pose.at(m.member_views[0]) * top_grasp();
      EXPECT_LT((g.pose_in_model.translation() - truth.translation()).norm(), 0.02);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 5);
}

TEST(ModelBuilder, KeepsTwoDissimilarFacesApart) {
  // a thin board: red on one side, blue on the other, seen from both sides
  SyntheticObject board{"board", {}, {}};
  Primitive p;
  p.size = {0.01, 0.2, 0.15};
  p.pose_in_object.translation() = Eigen::Vector3d(0, 0, 0.075);
  p.colour = {200, 200, 200};
  p.face_colours = {{220, 30, 30}, {30, 30, 220}};  // +x red, -x blue
  board.parts.push_back(p);
  ViewParams vp;
  vp.spacing = 0.006;
  std::mt19937_64 rng(3);
  std::vector<View> views;
  for (int i = 0; i < 4; ++i) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    // faces towards the robot (-x of the board faces -x of base) or away
    const double yaw = (i % 2 == 0 ? 3.14159 : 0.0) + 0.1 * i;
    pose.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    pose.translation() = Eigen::Vector3d(0.7, 0.05 * i - 0.05, 0.75);
    View v;
    v.id = i + 1;
    v.label = "board";
    v.cloud = render_view(board, pose, vp, rng).cloud;
    views.push_back(std::move(v));
  }
  auto models = build_models(views, threshold_decision());
  ASSERT_TRUE(models.ok());
  ASSERT_EQ(models->size(), 2u);
  for (const auto& m : *models) {
    ASSERT_EQ(m.member_views.size(), 2u);
    // members are the two red views or the two blue views
    EXPECT_EQ(m.member_views[0] % 2, m.member_views[1] % 2);
  }
}

TEST(ModelBuilder, DifferentObjectsOverTheWholeDataSetStayApart) {
  auto a = views_of(named("ball"), 3, 0.4, 1, 1, top_grasp());
  auto b = views_of(named("phone"), 3, 0.4, 2, 10, top_grasp());
  std::vector<View> all = a.views;
  for (auto& v : b.views) {
    v.label = "ball";  // a mislabel: the graph must still not merge them
    all.push_back(v);
  }
  BuildParams bp;
  bp.per_label = false;
  auto models = build_models(all, threshold_decision(), bp);
  ASSERT_TRUE(models.ok());
  for (const auto& m : *models) {
    const bool first = m.member_views.front() < 10;
    for (auto v : m.member_views) EXPECT_EQ(v < 10, first);
  }
}

TEST(ModelBuilder, SeededRunsAreIdenticalAndNewViewsJoinModels) {
  const auto scene = views_of(named("hammer"), 6, 0.4, 8, 1, top_grasp());
  std::vector<View> first(scene.views.begin(), scene.views.begin() + 4);
  std::vector<View> later(scene.views.begin() + 4, scene.views.end());
  auto m1 = build_models(first, threshold_decision());
  auto m2 = build_models(first, threshold_decision());
  ASSERT_TRUE(m1.ok() && m2.ok());
  ASSERT_EQ(m1->size(), m2->size());
  for (std::size_t i = 0; i < m1->size(); ++i)
    EXPECT_EQ((*m1)[i].member_views, (*m2)[i].member_views);
  const std::size_t before = m1->size();
  auto grown = add_views(*m1, later, threshold_decision());
  ASSERT_TRUE(grown.ok());
  std::size_t members = 0;
  for (const auto& m : *grown) members += m.member_views.size();
  EXPECT_EQ(members, 6u);
  EXPECT_LE(grown->size(), before + 1);
}

TEST(ModelBuilder, BadInput) {
  std::vector<View> views(2);
  views[0].id = views[1].id = 5;
  std::mt19937_64 rng(1);
  views[0].cloud = views[1].cloud = random_view(named("ball"), ViewParams{}, rng).cloud;
  auto r = build_models(views, threshold_decision());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "views");
  // unusable clouds are skipped, not fatal
  views[1].id = 6;
  views[1].cloud.points.resize(3);
  std::vector<std::int64_t> skipped;
  auto ok = build_models(views, threshold_decision(), BuildParams{}, nullptr, &skipped);
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(skipped, std::vector<std::int64_t>{6});
  BuildParams bad;
  bad.delta = -1;
  EXPECT_FALSE(build_models(views, threshold_decision(), bad).ok());
}

}  // namespace
}  // namespace grasplab::learning
