// End to end against a real SQLite file: demonstrations in the database ->
// models with grasps stored -> grasp statistics after a short training run
// -> learning run with its report; merge pairs round trip.
#include "grasplab/learning/dataset.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <random>

#include "grasplab/core/eigen.hpp"
#include "grasplab/learning/grasp_learning.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/synthetic.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::learning {
namespace {

using namespace grasplab::storage;

struct Db {
  std::filesystem::path dir;
  std::unique_ptr<Store> store;
  std::int64_t session_id = 0;
  Db() {
    std::string tmpl =
        (std::filesystem::temp_directory_path() / "grasplab_learning_XXXXXX").string();
    if (mkdtemp(tmpl.data())) dir = tmpl;
    auto s = open_store("sqlite:" + (dir / "lab.db").string());
    if (!s.ok()) {
      ADD_FAILURE() << s.error().to_string();
      return;
    }
    store = std::move(s).value();
    NewUser u;
    u.username = "participant_l";
    u.email = "l@example.org";
    u.created_at_ms = 1000;
    auto user = store->users().create(u);
    NewStudy ns;
    ns.name = "learning study";
    ns.created_at_ms = 1000;
    auto study = store->studies().create_study(ns);
    auto cond =
        store->studies().create_condition({study->id, "full", FeedbackLevel::full, "default"});
    auto env = store->environments().create({"env l", "default", 42, 1000});
    NewParticipantSession ps;
    ps.user_id = user->id;
    ps.study_id = study->id;
    ps.condition_id = cond->id;
    ps.environment_id = env->id;
    ps.started_at_ms = 2000;
    auto session = store->sessions().start(ps);
    EXPECT_TRUE(session.ok()) << session.error().to_string();
    session_id = session->id;
  }
  ~Db() {
    store.reset();
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

// Deterministic stand-in for the simulator: grasps above the object succeed.
class HeightTester : public GraspTester {
 public:
  GraspTrialResult try_grasp(const ObjectModel&, const ModelGrasp& g, std::uint64_t) override {
    return {g.source_view % 2 == 0, true, ""};
  }
};

TEST(Dataset, DemonstrationsToStoredModelsWithGraspStatistics) {
  Db db;
  ASSERT_TRUE(db.store);
  ViewParams vp;
  vp.spacing = 0.006;
  std::mt19937_64 rng(12);
  const auto objects = default_objects();
  for (const auto* name : {"cereal_box", "ball"}) {
    const auto& o = *std::find_if(objects.begin(), objects.end(),
                                  [&](const auto& x) { return x.name == name; });
    const Eigen::Isometry3d base = random_table_pose(o, vp, rng);
    for (int k = 0; k < 4; ++k) {
      Eigen::Isometry3d p = base;
      p.linear() =
          Eigen::AngleAxisd(0.3 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix() * base.linear();
      NewDemonstration d;
      d.session_id = db.session_id;
      d.time_ms = 3000 + k;
      d.label = std::string(name);
      Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
      g.translation() = p * Eigen::Vector3d(0, 0, 0.05);
      d.gripper_pose = to_pose(g);
      d.cloud = render_view(o, p, vp, rng).cloud;
      d.ground_truth = GroundTruth{std::string(name) + "_1", name, to_pose(p)};
      auto id = db.store->demonstrations().add(d);
      ASSERT_TRUE(id.ok()) << id.error().to_string();
    }
  }
  NewDemonstration unlabelled;
  unlabelled.session_id = db.session_id;
  unlabelled.cloud.points.push_back({0.7f, 0, 0.8f, 1, 2, 3});
  ASSERT_TRUE(db.store->demonstrations().add(unlabelled).ok());

  auto loaded = load_demonstrations(*db.store);
  ASSERT_TRUE(loaded.ok()) << loaded.error().to_string();
  EXPECT_EQ(loaded->views.size(), 8u);
  EXPECT_EQ(loaded->with_truth.size(), 8u);
  EXPECT_EQ(loaded->unlabelled, 1u);

  auto models = build_models(loaded->views, threshold_decision());
  ASSERT_TRUE(models.ok());
  auto ids = store_models(*db.store, *models, std::nullopt, 5000);
  ASSERT_TRUE(ids.ok()) << ids.error().to_string();
  ASSERT_EQ(ids->size(), models->size());

  // train the first stored model's grasps and write the statistics back
  auto m = load_model(*db.store, ids->front());
  ASSERT_TRUE(m.ok()) << m.error().to_string();
  EXPECT_EQ(m->member_views, models->front().member_views);
  ASSERT_EQ(m->grasps.size(), models->front().grasps.size());
  EXPECT_LT((m->grasps[0].pose_in_model.translation() -
             models->front().grasps[0].pose_in_model.translation())
                .norm(),
            1e-6);
  HeightTester tester;
  auto stored = db.store->models().list_grasps(ids->front());
  ASSERT_TRUE(stored.ok());
  std::vector<ModelGrasp> with_ids = m->grasps;
  for (std::size_t i = 0; i < with_ids.size(); ++i) with_ids[i].source_view = (*stored)[i].id;
  auto rep = train_grasps(*m, with_ids, tester, TrainingParams{});
  ASSERT_TRUE(rep.ok());
  std::vector<std::int64_t> kept_ids;
  for (const auto& g : rep->grasps) kept_ids.push_back(g.source_view);
  ASSERT_TRUE(store_trained_grasps(*db.store, ids->front(), kept_ids, rep->grasps).ok());
  auto after = db.store->models().list_grasps(ids->front());
  ASSERT_TRUE(after.ok());
  EXPECT_EQ(after->size(), rep->grasps.size());
  for (const auto& g : *after) {
    EXPECT_GE(g.attempts, 3);
    EXPECT_GT(g.successes, 0);
  }
  auto run = store_learning_run(*db.store, "grasp_training", "{\"epsilon\":1}", "trained", 6000);
  ASSERT_TRUE(run.ok()) << run.error().to_string();
  auto got = db.store->runs().get(*run);
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->report_text, "trained");
}

TEST(Dataset, MergePairsRoundTripWithLabels) {
  Db db;
  ASSERT_TRUE(db.store);
  std::vector<std::int64_t> demos;
  for (int i = 0; i < 2; ++i) {
    NewDemonstration d;
    d.session_id = db.session_id;
    d.label = "x";
    d.cloud.points.push_back({0.7f, 0, 0.8f, 1, 2, 3});
    auto id = db.store->demonstrations().add(d);
    ASSERT_TRUE(id.ok());
    demos.push_back(*id);
  }
  MergeMetrics m{0.8, 0.002, 12, 30, 4, 100, 0.01};
  ASSERT_TRUE(store_merge_pair(*db.store, demos[0], demos[1], m, true, true, 1).ok());
  ASSERT_TRUE(store_merge_pair(*db.store, demos[1], demos[0], m, std::nullopt, false, 1).ok());
  // with the registration: stored as b_to_a (target demo onto base demo)
  const Eigen::Isometry3d t =
      Eigen::Translation3d(0.02, -0.01, 0.004) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ());
  auto with_t = store_merge_pair(*db.store, demos[0], demos[1], m, std::nullopt, false, 2, t);
  ASSERT_TRUE(with_t.ok()) << with_t.error().to_string();
  auto stored = db.store->models().get_merge_pair(*with_t);
  ASSERT_TRUE(stored.ok());
  EXPECT_EQ(stored->a.id, demos[0]);
  EXPECT_EQ(stored->b.id, demos[1]);
  ASSERT_TRUE(stored->b_to_a.has_value());
  EXPECT_EQ(stored->b_to_a->frame, "base_link");
  EXPECT_TRUE(to_isometry(*stored->b_to_a).isApprox(t, 1e-12));
  EXPECT_FALSE(db.store->models().get_merge_pair(*with_t - 1)->b_to_a.has_value());
  auto pairs = load_labelled_merge_pairs(*db.store);
  ASSERT_TRUE(pairs.ok()) << pairs.error().to_string();
  ASSERT_EQ(pairs->size(), 1u);
  EXPECT_TRUE(pairs->front().second);
  EXPECT_DOUBLE_EQ(pairs->front().first.overlap, 0.8);
  EXPECT_FALSE(metrics_from_json("{\"overlap\": 1}").ok());
  EXPECT_FALSE(metrics_from_json("garbage").ok());
}

}  // namespace
}  // namespace grasplab::learning
