// End to end on a real SQLite file: simulated demonstrations recorded as
// demonstration records -> models -> simulator grasp training -> stored
// grasp statistics and learning runs; merge pairs labelled from ground truth.
#include "grasplab/trials/learning_runs.hpp"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include "grasplab/core/eigen.hpp"
#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/demonstration_generator.hpp"
#include "grasplab/trials/merge_pairs.hpp"
#include "grasplab/trials/object_sets.hpp"
#include "test_db.hpp"

namespace grasplab::trials {
namespace {

std::vector<sim::ObjectSpec> objects(std::initializer_list<const char*> names) {
  std::vector<sim::ObjectSpec> v;
  for (const char* n : names) v.push_back(*object_by_name(n));
  return v;
}

// Crowd (novice) demonstrations without head images: what most tests here
// need.
GenerateParams crowd_views(std::initializer_list<const char*> names, int views,
                           std::uint64_t seed) {
  GenerateParams gp;
  gp.objects = objects(names);
  gp.views_per_object = views;
  gp.profile = DemoProfile::kCrowd;
  gp.head_image = false;
  gp.seed = seed;
  return gp;
}

TEST(LearningRuns, GeneratedDemonstrationsToTrainedModelInTheDatabase) {
  testing::TempDb db;
  ASSERT_TRUE(db.store);
  GenerateParams gp;
  gp.objects = objects({"cup", "ball"});
  gp.views_per_object = 3;
  gp.profile = DemoProfile::kExpert;
  gp.expert_calibration_poses = 1;  // 2 calibration tries per grasp kind, not 10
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

  // the cup's two calibrated kinds (top-down over the centre and 30 % along
  // the long axis, 1.6 cm apart on the cup) alternate over its three views:
  // the grasps in the cup's frame are centre, off-centre, centre (the 3 mm
  // noise moves them at most 0.85 cm)
  ASSERT_TRUE(gen->expert_second_strategy.count("cup"));
  ASSERT_EQ(gen->per_object["cup"], 3);
  std::vector<Eigen::Vector3d> in_cup;
  for (const auto& item : *list) {
    if (item.label != std::optional<std::string>("cup")) continue;
    auto truth = db.store->demonstrations().ground_truth(item.id);
    ASSERT_TRUE(truth);
    const Eigen::Isometry3d cup_to_base = to_isometry(truth->object_pose);
    Eigen::Vector3d g = cup_to_base.inverse() * to_isometry(item.gripper_pose).translation();
    g.z() = 0;
    in_cup.push_back(g);
  }
  ASSERT_EQ(in_cup.size(), 3u);
  EXPECT_GT((in_cup[1] - in_cup[0]).norm(), 0.009) << "view 2 uses the second kind";
  EXPECT_LT((in_cup[2] - in_cup[0]).norm(), 0.009) << "view 3 the first again";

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

// The expert's calibration tries each grasp kind as planned and displaced as
// a recognised pose displaces it. On the bowl a top-down grasp over the
// centre (fingers inside the bowl, closing on the wall only when placed
// just so) scores below the rim grasp (a finger either side of the wall),
// which tolerates the error; with the centre grasp the expert's learned bowl
// grasps lifted the bowl in 1 or 2 of 10 evaluation trials, with the rim 10.
TEST(LearningRuns, ExpertCalibrationPrefersTheBowlsRimToItsCentre) {
  SimGraspTester tester(ten_objects());
  const sim::ObjectSpec bowl = *object_by_name("bowl");
  const ExpertCalibration cal = calibrate_expert(tester, bowl, 1, 3);
  EXPECT_EQ(cal.tries, 6);
  ASSERT_FALSE(cal.ranked.empty());
  EXPECT_STREQ(expert_strategy_name(cal.ranked.front().first), "top-down rim");
  int centre = -1, rim = -1;
  for (const auto& [kind, ok] : cal.ranked) {
    EXPECT_GE(ok, 0);
    EXPECT_LE(ok, cal.tries);
    if (kind == 0) centre = ok;
    if (kind == 6) rim = ok;
  }
  ASSERT_GE(centre, 0);
  EXPECT_GT(rim, centre) << "the rim tolerates the displaced tries";
  EXPECT_EQ(choose_expert_strategy(tester, bowl, 1, 3), cal.ranked.front().first);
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

// The strict truth test on simulator views: a turn about the object's own
// vertical axis (through its frame origin, the bottom centre) is wrong for a truck, a book and the
// striped ball, whose turned clouds still lie on their own surfaces; it is right for the plain
// bottle; a half-turn is right for the phone (same edges all round) only; a 13 mm slide along the
// book is wrong.
TEST(LearningRuns, TheTruthTestJudgesPosesUpToTheDeclaredSymmetryOnly) {
  TrialScenes scenes(twenty_nine_objects());
  const learning::BuildParams bp;
  struct Case {
    const char* object;
    double yaw;    // rad, about the vertical through the object's origin
    double slide;  // m, along the object's own x axis
    bool right;
  };
  const Case cases[] = {
      {"truck", 0, 0, true},        {"truck", M_PI, 0, false},     {"book", M_PI, 0, false},
      {"book", 0, 0.013, false},    {"ball", 1.0, 0, false},       {"bottle", 1.0, 0, true},
      {"bottle", 2.5, 0, true},     {"phone", M_PI, 0, true},      {"phone", M_PI / 2, 0, false},
      {"soup_can", 2.0, 0, true},   {"cereal_box", M_PI, 0, true}, {"cup", 0.35, 0, false},
      {"truck", 0.12, 0.006, true},
  };
  for (const Case& c : cases) {
    auto a = scenes.place(c.object, 11);
    auto b = scenes.place(c.object, 12);
    ASSERT_TRUE(a && b) << c.object;
    auto pb = learning::prepare_cloud(b->cloud, bp.prepare);
    ASSERT_TRUE(pb) << c.object;
    const Eigen::Isometry3d truth = a->object_to_base * b->object_to_base.inverse();
    // the error, applied in the base view about the object's vertical axis
    const Eigen::Vector3d centre = a->object_to_base.translation();
    Eigen::Isometry3d err = Eigen::Isometry3d::Identity();
    err.linear() = Eigen::AngleAxisd(c.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    err.translation() = centre - err.linear() * centre +
                        a->object_to_base.linear() * Eigen::Vector3d(c.slide, 0, 0);
    const Eigen::Isometry3d estimate = err * truth;
    EXPECT_EQ(learning::merge_matches_truth(*pb, estimate, a->object_to_base, b->object_to_base,
                                            symmetry_of(c.object)),
              c.right)
        << c.object << " turned " << c.yaw << " rad, slid " << c.slide << " m (symmetry "
        << describe(symmetry_of(c.object)) << ")";
  }
}

TEST(LearningRuns, PairsTreeAndDecisionFromTheDatabase) {
  testing::TempDb db;
  ASSERT_TRUE(db.store);
  GenerateParams gp = crowd_views({"cup", "bone"}, 4, 4);
  auto gen = generate_demonstrations(*db.store, gp);
  ASSERT_TRUE(gen) << gen.error().to_string();
  PairsParams pp;
  pp.label_from_truth = true;
  pp.similar_pairs = 5;
  auto pairs = run_propose_pairs(*db.store, pp);
  ASSERT_TRUE(pairs) << pairs.error().to_string();
  EXPECT_GT(pairs->proposed, 0);
  EXPECT_EQ(pairs->unlabelled, 0);
  EXPECT_EQ(pairs->correct + pairs->wrong, pairs->proposed);
  // cup-bone pairs are wrong merges whatever the registration found
  EXPECT_EQ(pairs->similar_object, 5) << gen->per_object["cup"] << " " << gen->per_object["bone"];
  EXPECT_GE(pairs->wrong, pairs->similar_object + pairs->mislabelled);
  auto stored = db.store->models().list_merge_pairs(std::nullopt, 0, 100);
  ASSERT_TRUE(stored);
  EXPECT_EQ(static_cast<int>(stored->size()), pairs->proposed);
  for (const auto& p : *stored) EXPECT_EQ(p.source, storage::LabelSource::simulation);
  // Every pair keeps the registration it was measured with (b = target view
  // moved onto a = base view): recomputing the metrics with the stored
  // transform gives the stored metrics, and on a pair labelled correct the
  // stored transform brings the target onto the base as the truth does.
  auto gt = load_ground_truth_views(*db.store, {});
  ASSERT_TRUE(gt) << gt.error().to_string();
  std::map<std::int64_t, const GroundTruthView*> by_id;
  for (const GroundTruthView& v : *gt) by_id[v.view.id] = &v;
  const learning::BuildParams bp;
  int checked_correct = 0, identity_worse = 0;
  for (const auto& p : *stored) {
    ASSERT_TRUE(p.b_to_a.has_value()) << "pair " << p.id;
    EXPECT_EQ(p.b_to_a->frame, "base_link");
    ASSERT_TRUE(by_id.count(p.a.id) && by_id.count(p.b.id));
    const GroundTruthView& base = *by_id[p.a.id];
    const GroundTruthView& target = *by_id[p.b.id];
    auto pb = learning::prepare_cloud(base.view.cloud, bp.prepare);
    auto pt = learning::prepare_cloud(target.view.cloud, bp.prepare);
    ASSERT_TRUE(pb && pt);
    const Eigen::Isometry3d t = to_isometry(*p.b_to_a);
    const learning::MergeMetrics again = learning::compute_merge_metrics(*pb, *pt, t, bp.delta);
    auto kept = learning::metrics_from_json(p.metrics_json);
    ASSERT_TRUE(kept);
    EXPECT_NEAR(again.overlap, kept->overlap, 0.01) << "pair " << p.id;
    EXPECT_NEAR(again.distance_error, kept->distance_error, 2e-4) << "pair " << p.id;
    if (p.label != storage::MergeLabel::yes) continue;
    EXPECT_TRUE(learning::merge_matches_truth(*pt, t, base.object_to_base, target.object_to_base,
                                              target.symmetry))
        << "pair " << p.id;
    ++checked_correct;
    const learning::MergeMetrics unmoved =
        learning::compute_merge_metrics(*pb, *pt, Eigen::Isometry3d::Identity(), bp.delta);
    identity_worse += unmoved.overlap < again.overlap;
  }
  EXPECT_GE(checked_correct, 1);
  EXPECT_EQ(identity_worse, checked_correct) << "views at other poses do not overlap unmoved";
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

TEST(LearningRuns, MergePairsAreLabelledFromTruthWithSimilarObjectNegatives) {
  // two lookalike boxes (the book and the thinner notebook of the 29) and a
  // third object; views from the simulator with their truth
  TrialScenes scenes(twenty_nine_objects());
  std::vector<GroundTruthView> views;
  std::int64_t id = 1;
  for (const char* object : {"book", "notebook", "ball"})
    for (std::uint64_t seed : {11, 12}) {
      auto placed = scenes.place(object, seed);
      ASSERT_TRUE(placed) << placed.error().to_string();
      GroundTruthView v;
      v.view.id = id++;
      v.view.label = object;
      v.view.cloud = placed->cloud;
      v.object = object;
      v.object_to_base = placed->object_to_base;
      views.push_back(v);
    }
  views[5].view.label = "book";  // a mislabelled ball: one label, two objects
  MergePairSetParams mp;
  mp.similar_objects = 1;
  mp.max_similar_object = 50;
  PairSetSummary summary;
  auto pairs = label_merge_pairs(views, mp, &summary);
  ASSERT_TRUE(pairs) << pairs.error().to_string();
  // same label: book-book, notebook-notebook and the three pairs of the
  // "book" label with the mislabelled ball
  EXPECT_EQ(summary.same_label, 4);
  EXPECT_EQ(summary.mislabelled, 2);
  int similar_book_notebook = 0;
  for (const TruthPair& tp : *pairs) {
    if (tp.base_object != tp.target_object) {
      EXPECT_FALSE(tp.correct) << tp.base_object << " onto " << tp.target_object;
    }
    if (tp.kind == PairKind::kSimilarObject &&
        std::set<std::string>{tp.base_object, tp.target_object} ==
            std::set<std::string>{"book", "notebook"})
      ++similar_book_notebook;
  }
  // the book's nearest lookalike is the notebook: its 4 cross pairs are in
  EXPECT_EQ(similar_book_notebook, 4);
  EXPECT_EQ(summary.similar_object + summary.same_label, static_cast<int>(pairs->size()));
  EXPECT_GE(summary.same_label_correct, 1) << "two book views register correctly";
  // the same pairs and labels on one thread
  mp.threads = 1;
  auto again = label_merge_pairs(views, mp);
  ASSERT_TRUE(again);
  ASSERT_EQ(again->size(), pairs->size());
  for (std::size_t i = 0; i < pairs->size(); ++i) {
    EXPECT_EQ((*again)[i].correct, (*pairs)[i].correct);
    EXPECT_DOUBLE_EQ((*again)[i].metrics.overlap, (*pairs)[i].metrics.overlap);
  }
}

TEST(LearningRuns, EvaluateTrainsAndTriesGraspsOnWorkerThreadsAndStoresTheTable) {
  testing::TempDb db;
  ASSERT_TRUE(db.store);
  GenerateParams gp = crowd_views({"cup"}, 2, 5);
  gp.study_name = "simulated crowd (10 objects)";
  auto gen = generate_demonstrations(*db.store, gp);
  ASSERT_TRUE(gen) << gen.error().to_string();
  ASSERT_GE(gen->demonstrations, 1);
  EvaluateParams ep;
  ep.out_dir = (db.dir / "report2").string();
  ep.iterations = 1;
  ep.max_grasps = 2;
  ep.eval_trials = 2;
  ep.max_training_trials = 7;
  ep.threads = 2;
  ep.every_set_object = false;  // the cup only (every object: EvaluateHasARowForTheBook...)
  int last_done = 0, last_total = 0;
  auto r = run_evaluate(*db.store, ep, [&](const std::string& stage, int done, int total) {
    if (stage == "grasp trials") last_done = done, last_total = total;
  });
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(last_total, 2) << "one job per object and source: crowd, geometric";
  EXPECT_EQ(last_done, 2);
  ASSERT_EQ(r->grasps.size(), 2u);
  const GraspObjectResult* crowd = nullptr;
  for (const GraspObjectResult& g : r->grasps) {
    EXPECT_EQ(g.object, "cup");
    EXPECT_EQ(g.section, "10 objects");
    EXPECT_EQ(g.eval_trials, 2) << g.source;
    EXPECT_GT(g.stats.trials, 0) << g.source;
    if (g.source == "crowd") crowd = &g;
  }
  ASSERT_NE(crowd, nullptr);
  EXPECT_TRUE(crowd->has_learned) << crowd->note;
  EXPECT_LE(crowd->training_trials, 7);
  EXPECT_GE(crowd->training_trials, 3) << "every trained grasp is tried";
  EXPECT_EQ(crowd->stats.trials, crowd->training_trials + crowd->eval_trials);
  EXPECT_GE(crowd->eval_successes, 1) << "a demonstrated cup grasp that lifted the cup once";
  EXPECT_NE(r->report_markdown.find("Grasp trials in numbers"), std::string::npos);
  EXPECT_NE(r->report_markdown.find("| cup | crowd | "), std::string::npos);
  auto runs = db.store->runs().list(5);
  ASSERT_TRUE(runs);
  ASSERT_FALSE(runs->empty());
  EXPECT_EQ((*runs)[0].kind, "evaluate");
  EXPECT_EQ((*runs)[0].status, storage::RunStatus::succeeded);
  auto stored = db.store->runs().get((*runs)[0].id);
  ASSERT_TRUE(stored);
  EXPECT_NE(stored->report_text.find("| cup | geometric | "), std::string::npos);
  // one thread: the same figures (every trial's pose comes from its seed)
  ep.threads = 1;
  ep.out_dir = (db.dir / "report1").string();
  auto one = run_evaluate(*db.store, ep);
  ASSERT_TRUE(one) << one.error().to_string();
  ASSERT_EQ(one->grasps.size(), r->grasps.size());
  for (std::size_t i = 0; i < r->grasps.size(); ++i) {
    EXPECT_EQ(one->grasps[i].source, r->grasps[i].source);
    EXPECT_EQ(one->grasps[i].eval_successes, r->grasps[i].eval_successes);
    EXPECT_EQ(one->grasps[i].training_trials, r->grasps[i].training_trials);
    EXPECT_EQ(one->grasps[i].high, r->grasps[i].high);
  }
}

// Fig. 14 covers every object of the ten, also those no demonstration shows:
// the geometric planner still tries them and the caption names them. The
// board book is demonstrated like any other object (fair coverage's extra
// attempts are there for objects the profile rarely lifts).
TEST(LearningRuns, EvaluateHasARowForEveryObjectAndNamesTheUnlearnedOnes) {
  testing::TempDb db;
  ASSERT_TRUE(db.store);
  GenerateParams gp = crowd_views({"cup", "book"}, 2, 5);
  gp.min_per_object = 2;
  gp.extra_attempts_per_object = 3;
  gp.study_name = "simulated crowd (10 objects)";
  auto gen = generate_demonstrations(*db.store, gp);
  ASSERT_TRUE(gen) << gen.error().to_string();
  ASSERT_GE(gen->per_object["cup"], 1);
  EXPECT_GE(gen->per_object["book"], 1) << "the crowd lifts the board book";
  EXPECT_LE(gen->attempts_per_object["book"], 2 * gp.max_attempts_per_view + 3)
      << "every wanted view's attempts, then at most the bounded extra ones";
  EvaluateParams ep;
  ep.out_dir = (db.dir / "report").string();
  ep.iterations = 1;
  ep.max_grasps = 1;
  ep.eval_trials = 1;
  ep.max_training_trials = 3;
  auto r = run_evaluate(*db.store, ep);
  ASSERT_TRUE(r) << r.error().to_string();
  std::set<std::string> geometric_rows, crowd_rows;
  for (const GraspObjectResult& g : r->grasps) {
    if (g.source == "geometric") geometric_rows.insert(g.object);
    if (g.source == "crowd") crowd_rows.insert(g.object);
  }
  EXPECT_EQ(geometric_rows.size(), 10u) << "a row for every object of the ten";
  EXPECT_TRUE(crowd_rows.count("book")) << "the book has a learned row";
  EXPECT_FALSE(crowd_rows.count("bowl")) << "no bowl was demonstrated";
  EXPECT_NE(r->report_markdown.find("Not learned: bowl: no crowd model"), std::string::npos)
      << r->report_markdown;
  EXPECT_EQ(r->report_markdown.find("book: no crowd model"), std::string::npos);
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
  ep.out_dir = (db.dir / "r").string();
  ep.threads = 0;
  EXPECT_EQ(run_evaluate(*db.store, ep).error().field, "threads");
  ep.threads = 2;
  ep.max_training_trials = 0;
  EXPECT_EQ(run_evaluate(*db.store, ep).error().field, "max_training_trials");
  std::vector<GroundTruthView> none;
  MergePairSetParams mp;
  mp.similar_objects = 0;
  EXPECT_EQ(label_merge_pairs(none, mp).error().field, "similar_objects");
}

}  // namespace
}  // namespace grasplab::trials
