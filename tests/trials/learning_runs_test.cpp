// End to end on a real SQLite file: simulated demonstrations recorded as
// demonstration records -> models -> simulator grasp training -> stored
// grasp statistics and learning runs; merge pairs labelled from ground truth.
#include "grasplab/trials/learning_runs.hpp"

#include <gtest/gtest.h>

#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/demonstration_generator.hpp"
#include "grasplab/trials/object_sets.hpp"
#include "test_db.hpp"

namespace grasplab::trials {
namespace {

std::vector<sim::ObjectSpec> objects(std::initializer_list<const char*> names) {
  std::vector<sim::ObjectSpec> v;
  for (const char* n : names) v.push_back(*object_by_name(n));
  return v;
}

TEST(LearningRuns, GeneratedDemonstrationsToTrainedModelInTheDatabase) {
  testing::TempDb db;
  ASSERT_TRUE(db.store);
  GenerateParams gp;
  gp.objects = objects({"cup", "ball"});
  gp.views_per_object = 3;
  gp.profile = DemoProfile::kExpert;
  gp.now_ms = 1000;
  int calls = 0;
  auto gen = generate_demonstrations(*db.store, gp, [&](int done, int total) {
    ++calls;
    EXPECT_LE(done, total);
  });
  ASSERT_TRUE(gen) << gen.error().to_string();
  EXPECT_EQ(calls, 6);
  EXPECT_GE(gen->per_object["cup"], 2);
  EXPECT_GE(gen->per_object["ball"], 2);

  // the records look like lab data: cloud, pose, pressures, image, truth
  auto list = db.store->demonstrations().list({});
  ASSERT_TRUE(list);
  ASSERT_EQ(static_cast<int>(list->size()), gen->demonstrations);
  auto d = db.store->demonstrations().get(list->front().id);
  ASSERT_TRUE(d);
  EXPECT_GT(d->cloud.size(), 50u);
  EXPECT_EQ(d->left_finger.values.size(), 15u);
  float squeeze = 0;
  for (float f : d->left_finger.values) squeeze += f;
  EXPECT_GT(squeeze, 0.0f) << "the finger felt the object";
  ASSERT_GE(d->head_image_jpeg.size(), 3u);
  EXPECT_EQ(d->head_image_jpeg[0], 0xFF);
  auto gt = db.store->demonstrations().ground_truth(list->front().id);
  ASSERT_TRUE(gt);
  EXPECT_EQ(gt->object_name, *list->front().label);

  BuildModelsParams bp;
  bp.now_ms = 2000;
  auto built = run_build_models(*db.store, bp);
  ASSERT_TRUE(built) << built.error().to_string();
  EXPECT_GE(built->model_ids.size(), 2u);
  EXPECT_EQ(built->decision, "threshold rule");

  TrainGraspsParams tp;
  tp.label = "cup";
  tp.max_grasps = 2;
  tp.now_ms = 3000;
  auto trained = run_train_grasps(*db.store, tp);
  ASSERT_TRUE(trained) << trained.error().to_string();
  ASSERT_FALSE(trained->models.empty());
  int attempts = 0, successes = 0;
  for (const ModelTraining& m : trained->models) {
    EXPECT_EQ(m.object, "cup");
    auto grasps = db.store->models().list_grasps(m.model_id);
    ASSERT_TRUE(grasps);
    // trained grasps with successes, plus grasps left out by --max-grasps
    EXPECT_EQ(grasps->size(), m.grasps - m.outliers - m.removed);
    for (const auto& g : *grasps) {
      attempts += static_cast<int>(g.attempts);
      successes += static_cast<int>(g.successes);
      if (g.attempts > 0) {
        EXPECT_GT(g.successes, 0) << "zero-success grasps are removed";
      }
    }
  }
  EXPECT_GT(trained->tester.trials, 0);
  EXPECT_GT(successes, 0) << "expert cup grasps work in the simulator";
  EXPECT_GE(attempts, successes);

  auto runs = db.store->runs().list(10);
  ASSERT_TRUE(runs);
  ASSERT_EQ(runs->size(), 2u);
  EXPECT_EQ((*runs)[0].kind, "grasp_training");
  EXPECT_EQ((*runs)[0].status, storage::RunStatus::succeeded);
  EXPECT_EQ((*runs)[1].kind, "build_models");
}

TEST(LearningRuns, ExpertHoldsTheToyByItsBodyNotItsHat) {
  SimGraspTester tester(property_objects());
  const sim::ObjectSpec toy = *object_by_name("toy");
  const int s = choose_expert_strategy(tester, toy, 1);
  EXPECT_TRUE(s == 1 || s == 2 || s == 5) << expert_strategy_name(s);
  int ok = 0;
  for (std::uint64_t seed : {71, 72}) {
    auto planner = [&](const PlacedObject& placed, sim::Environment& env) {
      return std::vector<Eigen::Isometry3d>{
          profile_grasp(DemoProfile::kExpert, toy, placed, env, seed, s)};
    };
    ok += tester.run_planned_trial("toy", planner, seed).success;
  }
  EXPECT_GE(ok, 1);
}

TEST(LearningRuns, AutoLabellingMarksCorrectMergeCorrectAndWrongOneWrong) {
  TrialScenes scenes(ten_objects());
  auto a = scenes.place("book", 11);
  auto b = scenes.place("book", 12);
  ASSERT_TRUE(a && b);
  const learning::BuildParams bp;
  auto pa = learning::prepare_cloud(a->cloud, bp.prepare);
  auto pb = learning::prepare_cloud(b->cloud, bp.prepare);
  ASSERT_TRUE(pa && pb);
  const Eigen::Isometry3d truth = a->object_to_base * b->object_to_base.inverse();
  EXPECT_TRUE(learning::merge_matches_truth(*pa, *pb, truth, truth));
  Eigen::Isometry3d wrong = truth;
  wrong.linear() =
      Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitZ()).toRotationMatrix() * truth.linear();
  wrong.translation() += Eigen::Vector3d(0.04, -0.03, 0);
  EXPECT_FALSE(learning::merge_matches_truth(*pa, *pb, wrong, truth));
}

TEST(LearningRuns, PairsTreeAndDecisionFromTheDatabase) {
  testing::TempDb db;
  ASSERT_TRUE(db.store);
  GenerateParams gp;
  gp.objects = objects({"book", "bone"});
  gp.views_per_object = 4;
  gp.profile = DemoProfile::kCrowd;
  gp.head_image = false;
  gp.seed = 4;
  auto gen = generate_demonstrations(*db.store, gp);
  ASSERT_TRUE(gen) << gen.error().to_string();
  PairsParams pp;
  pp.label_from_truth = true;
  auto pairs = run_propose_pairs(*db.store, pp);
  ASSERT_TRUE(pairs) << pairs.error().to_string();
  EXPECT_GT(pairs->proposed, 0);
  EXPECT_EQ(pairs->unlabelled, 0);
  EXPECT_EQ(pairs->correct + pairs->wrong, pairs->proposed);
  auto stored = db.store->models().list_merge_pairs(std::nullopt, 0, 100);
  ASSERT_TRUE(stored);
  EXPECT_EQ(static_cast<int>(stored->size()), pairs->proposed);
  for (const auto& p : *stored) EXPECT_EQ(p.source, storage::LabelSource::simulation);
  // without truth the pairs wait for a researcher's yes/no
  PairsParams unl;
  unl.max_pairs = 2;
  auto open = run_propose_pairs(*db.store, unl);
  ASSERT_TRUE(open);
  EXPECT_EQ(open->unlabelled, open->proposed);
  // too few labelled pairs of both kinds: a clear error, a failed run
  TrainTreeParams tp;
  tp.labels = PairLabels::kResearcher;
  auto tree = run_train_tree(*db.store, tp);
  ASSERT_FALSE(tree);
  EXPECT_EQ(tree.error().field, "labels");
  auto decision = load_merge_decision(*db.store);
  ASSERT_TRUE(decision);
  EXPECT_EQ(decision->source, "threshold rule");
}

TEST(LearningRuns, BadParametersAreNamed) {
  testing::TempDb db;
  ASSERT_TRUE(db.store);
  GenerateParams gp;
  EXPECT_EQ(generate_demonstrations(*db.store, gp).error().field, "objects");
  gp.objects = objects({"cup"});
  gp.views_per_object = 0;
  EXPECT_EQ(generate_demonstrations(*db.store, gp).error().field, "views");
  TrainTreeParams tp;
  tp.folds = 1;
  EXPECT_EQ(run_train_tree(*db.store, tp).error().field, "folds");
  EXPECT_EQ(run_train_grasps(*db.store, {}).error().code, "not_found");
  EXPECT_EQ(run_build_models(*db.store, {}).error().code, "not_found");
  EvaluateParams ep;
  EXPECT_EQ(run_evaluate(*db.store, ep).error().field, "out");
}

}  // namespace
}  // namespace grasplab::trials
