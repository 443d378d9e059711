// Recognition among six synthetic objects of distinct shape and colour,
// "unknown" for unseen objects, pose and grasps carried into the scene.
#include "grasplab/learning/recognition.hpp"

#include <gtest/gtest.h>

#include <random>

#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/synthetic.hpp"

namespace grasplab::learning {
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
        Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
        g.translation() = p * Eigen::Vector3d(0, 0, 0.05);
        v.grasps = {g};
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
    // every demonstrated grasp was 5 cm above the object origin: so it is in the scene
    const Eigen::Vector3d truth = v.object_to_base * Eigen::Vector3d(0, 0, 0.05);
    EXPECT_LT((r->grasps[i].pose_in_model.translation() - truth).norm(), 0.03);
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

}  // namespace
}  // namespace grasplab::learning
