// Recognition among six synthetic objects of distinct shape and colour,
// "unknown" for unseen objects, pose and grasps carried into the scene.
#include "grasplab/learning/recognition.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/learning/synthetic.hpp"

namespace grasplab::learning {
namespace {

// A demonstrated grasp in the object's frame: 4 cm off the vertical axis,
// turned 35 degrees about it, approaching from above (tool x down).
Eigen::Isometry3d grasp_in_object() {
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.translation() = Eigen::Vector3d(0.04, 0.015, 0.05);
  g.linear() = (Eigen::AngleAxisd(0.61, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(1.5708, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  return g;
}

}  // namespace
namespace {

class RecognitionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    objects_ = new std::vector<SyntheticObject>();
    for (const auto& o : default_objects())
      if (o.name == "cereal_box" || o.name == "soda_can" || o.name == "ball" ||
          o.name == "bracket" || o.name == "bottle" || o.name == "hammer")
        objects_->push_back(o);
    recognizer_ = new Recognizer();
    ViewParams vp;
    vp.spacing = 0.006;
    std::mt19937_64 rng(77);
    std::vector<View> views;
    std::int64_t id = 1;
    for (const auto& o : *objects_) {
      // views all round the object so the model covers every side
      for (int k = 0; k < 8; ++k) {
        Eigen::Isometry3d p = random_table_pose(o, vp, rng);
        p.linear() = Eigen::AngleAxisd(0.78 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix();
        View v;
        v.id = id++;
        v.label = o.name;
        v.cloud = render_view(o, p, vp, rng).cloud;
        // an off-axis grasp with a known orientation, so a model or a
        // recognition with a wrong yaw puts it somewhere else
        v.grasps = {p * grasp_in_object()};
        views.push_back(std::move(v));
      }
    }
    auto models = build_models(views, threshold_decision());
    ASSERT_TRUE(models.ok());
    model_count_ = models->size();
    for (auto& m : *models) ASSERT_TRUE(recognizer_->add_model(std::move(m)).ok());
  }
  static void TearDownTestSuite() {
    delete recognizer_;
    delete objects_;
  }
  static std::vector<SyntheticObject>* objects_;
  static Recognizer* recognizer_;
  static std::size_t model_count_;
};
std::vector<SyntheticObject>* RecognitionTest::objects_ = nullptr;
Recognizer* RecognitionTest::recognizer_ = nullptr;
std::size_t RecognitionTest::model_count_ = 0;

TEST_F(RecognitionTest, PicksTheRightObject) {
  ViewParams vp;
  vp.spacing = 0.006;
  std::mt19937_64 rng(1234);
  int right = 0, total = 0;
  for (const auto& o : *objects_) {
    for (int k = 0; k < 4; ++k) {
      const auto v = random_view(o, vp, rng);
      auto r = recognizer_->recognise(v.cloud);
      ASSERT_TRUE(r.ok()) << r.error().to_string();
      ++total;
      if (r->known && r->label == o.name)
        ++right;
      else
        ADD_FAILURE() << o.name << " recognised as " << r->label << " err " << r->error;
      EXPECT_LE(r->candidates, recognizer_->params().max_candidates);
    }
  }
  EXPECT_GE(right, total - 1) << "models " << model_count_;
}

TEST_F(RecognitionTest, SaysUnknownForUnseenObjects) {
  ViewParams vp;
  vp.spacing = 0.006;
  std::mt19937_64 rng(5);
  for (const auto& o : unseen_objects()) {
    for (int k = 0; k < 2; ++k) {
      auto r = recognizer_->recognise(random_view(o, vp, rng).cloud);
      ASSERT_TRUE(r.ok());
      EXPECT_FALSE(r->known) << o.name << " taken for " << r->label << " err " << r->error;
      EXPECT_EQ(r->label, "unknown");
      EXPECT_TRUE(r->grasps.empty());
    }
  }
}

TEST_F(RecognitionTest, ReturnsModelPoseAndGraspsInTheScene) {
  ViewParams vp;
  vp.spacing = 0.006;
  std::mt19937_64 rng(99);
  const auto& box = objects_->front();  // cereal_box: faces of distinct colours
  const auto v = random_view(box, vp, rng);
  auto r = recognizer_->recognise(v.cloud);
  ASSERT_TRUE(r.ok());
  ASSERT_TRUE(r->known);
  ASSERT_EQ(r->label, box.name);
  const ObjectModel* m = nullptr;
  for (std::size_t i = 0; i < recognizer_->size(); ++i)
    if (recognizer_->model(i).id == r->model_id) m = &recognizer_->model(i);
  ASSERT_NE(m, nullptr);
  ASSERT_EQ(r->grasps.size(), m->grasps.size());
  for (std::size_t i = 0; i < m->grasps.size(); ++i) {
    const Eigen::Isometry3d expect = r->model_to_scene * m->grasps[i].pose_in_model;
    EXPECT_LT((r->grasps[i].pose_in_model.matrix() - expect.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    // every demonstrated grasp was the same off-axis grasp in the object's
    // frame: in the scene it must be there, within 1 cm and 10 degrees
    const Eigen::Isometry3d truth = v.object_to_base * grasp_in_object();
    const Eigen::Isometry3d& got = r->grasps[i].pose_in_model;
    EXPECT_LT((got.translation() - truth.translation()).norm(), 0.01) << "grasp " << i;
    EXPECT_LT(Eigen::AngleAxisd(got.linear().transpose() * truth.linear()).angle(), 0.1745)
        << "grasp " << i;
  }
}

TEST_F(RecognitionTest, IndexProposesFewCandidates) {
  ViewParams vp;
  std::mt19937_64 rng(8);
  auto q = prepare_cloud(random_view(objects_->at(2), vp, rng).cloud);  // ball
  ASSERT_TRUE(q.ok());
  const auto c = recognizer_->candidates(*q);
  EXPECT_LE(c.size(), recognizer_->params().max_candidates);
  EXPECT_GE(c.size(), 1u);
  bool has_ball = false;
  for (auto i : c) has_ball |= recognizer_->model(i).label == "ball";
  EXPECT_TRUE(has_ball);
}

TEST_F(RecognitionTest, BadQueryIsAnError) {
  EXPECT_FALSE(recognizer_->recognise(PointCloud{}).ok());
  PointCloud nan;
  nan.points.push_back({std::numeric_limits<float>::quiet_NaN(), 0, 0, 0, 0, 0});
  auto r = recognizer_->recognise(nan);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "invalid_argument");
}

// A 6 cm ball with six coloured stripes (meridian bands, like the
// simulator's hacky-sack ball): every turn about the vertical fits its
// shape, only the colour tells them apart. The model is the exact union of
// eight views (true poses), so only the recogniser is under test.
class StripedBall : public ::testing::Test {
 protected:
  static constexpr double kRadius = 0.03;
  // stripe colour of a point given the ball's pose
  static void paint(PointCloud* c, const Eigen::Isometry3d& object_to_base) {
    const Eigen::Isometry3d inv = object_to_base.inverse();
    for (auto& pt : c->points) {
      const Eigen::Vector3d q = inv * Eigen::Vector3d(pt.x, pt.y, pt.z);
      const double az = std::atan2(q.y(), q.x()) + 3.14159265358979;  // [0, 2 pi]
      const bool orange = static_cast<int>(az / (3.14159265358979 / 3)) % 2 == 0;
      pt.r = orange ? 240 : 120;
      pt.g = orange ? 130 : 40;
      pt.b = orange ? 30 : 150;
    }
  }
  static SyntheticView view(const SyntheticObject& o, double yaw, std::mt19937_64& rng) {
    ViewParams vp;
    vp.spacing = 0.003;
    Eigen::Isometry3d pose = random_table_pose(o, vp, rng);
    pose.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    SyntheticView v = render_view(o, pose, vp, rng);
    paint(&v.cloud, v.object_to_base);
    return v;
  }
  static SyntheticObject ball() {
    SyntheticObject o;
    o.name = "striped_ball";
    Primitive s;
    s.kind = Primitive::Kind::kSphere;
    s.size = Eigen::Vector3d(kRadius, 0, 0);
    s.pose_in_object.translation() = Eigen::Vector3d(0, 0, kRadius);
    o.parts.push_back(s);
    return o;
  }
  // model frame = the first view's base_link
  static ObjectModel model(std::mt19937_64& rng) {
    const SyntheticObject o = ball();
    ObjectModel m;
    m.id = 1;
    m.label = o.name;
    Eigen::Isometry3d first = Eigen::Isometry3d::Identity();
    for (int k = 0; k < 8; ++k) {
      const SyntheticView v = view(o, 0.78 * k, rng);
      if (k == 0) {
        first = v.object_to_base;
        m.cloud = v.cloud;
      } else {
        m.cloud = merge_clouds(m.cloud, v.cloud, first * v.object_to_base.inverse(), 0.004);
      }
    }
    return m;
  }
};

TEST_F(StripedBall, ColourYawSweepAlignsTheStripes) {
  std::mt19937_64 rng(5);
  RecognitionParams with, without;
  without.yaw_sweep = false;
  Recognizer rec(with), plain(without);
  const ObjectModel m = model(rng);
  ASSERT_TRUE(rec.add_model(m).ok());
  ASSERT_TRUE(plain.add_model(m).ok());
  std::uniform_real_distribution<double> yaw(0, 6.283);
  int known = 0, known_plain = 0;
  double err = 0, err_plain = 0;
  constexpr int kQueries = 6;
  for (int k = 0; k < kQueries; ++k) {
    const SyntheticView v = view(ball(), yaw(rng), rng);
    auto r = rec.recognise(v.cloud);
    auto rp = plain.recognise(v.cloud);
    ASSERT_TRUE(r.ok() && rp.ok());
    known += r->known;
    known_plain += rp->known;
    err += r->error;
    err_plain += rp->error;
    if (r->known) {
      // the recovered pose puts the stripes where they are: the model
      // moved into the scene agrees in colour with the view
      EXPECT_LT(r->metrics.colour_error, 40.0) << "query " << k;
    }
  }
  EXPECT_EQ(known, kQueries);
  EXPECT_LT(err, err_plain);  // the sweep is what makes the difference
  RecordProperty("known_without_sweep", known_plain);
}

}  // namespace
}  // namespace grasplab::learning
