// The simulator-backed grasp tester: real attempts in the simulated lab.
#include "grasplab/trials/sim_grasp_tester.hpp"

#include <gtest/gtest.h>

#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/recognition.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/trials/object_sets.hpp"

namespace grasplab::trials {
namespace {

// A top-down grasp of the object from ground truth, in the object's frame.
Eigen::Isometry3d good_grasp_in_object(SimGraspTester& t, const std::string& object) {
  auto placed = t.scenes().place(object, 1);
  EXPECT_TRUE(placed) << placed.error().to_string();
  auto env = t.scenes().environment(object);
  auto plan = sim::top_down_grasp_for(**env, object);
  EXPECT_TRUE(plan);
  return placed->object_to_base.inverse() * plan->grasp;
}

TEST(SimGraspTester, KnownGoodGraspSucceedsAndFarGraspFails) {
  SimGraspTester t(ten_objects());
  const Eigen::Isometry3d good = good_grasp_in_object(t, "cup");
  const TrialRecord ok = t.run_object_trial("cup", good, 21);
  EXPECT_TRUE(ok.placed);
  EXPECT_TRUE(ok.reachable) << ok.note;
  EXPECT_TRUE(ok.success) << ok.note;
  // the same grasp 15 cm beside the object closes on air
  Eigen::Isometry3d far = good;
  far.translation() += Eigen::Vector3d(0.0, 0.15, 0.0);
  const TrialRecord bad = t.run_object_trial("cup", far, 21);
  EXPECT_FALSE(bad.success);
  EXPECT_FALSE(bad.note.empty());
  EXPECT_EQ(t.stats().trials, 2);
  EXPECT_EQ(t.stats().succeeded, 1);
  EXPECT_GT(t.stats().mean_ms(), 0.0);
}

TEST(SimGraspTester, FreshPosePerSeedAndDeterministic) {
  SimGraspTester a(ten_objects());
  auto p1 = a.scenes().place("ball", 5);
  auto p3 = a.scenes().place("ball", 6);
  auto p2 = a.scenes().place("ball", 5);  // the same seed after another placement
  ASSERT_TRUE(p1 && p2 && p3);
  EXPECT_LT((p1->object_to_base.translation() - p2->object_to_base.translation()).norm(), 1e-6);
  EXPECT_GT((p1->object_to_base.translation() - p3->object_to_base.translation()).norm(), 0.005);
  EXPECT_GT(p1->cloud.size(), 50u);
  EXPECT_GT(p1->truth_fraction, 0.9);
  // whole trials repeat exactly for one seed, whatever ran before
  const Eigen::Isometry3d g = good_grasp_in_object(a, "ball");
  const TrialRecord r1 = a.run_object_trial("ball", g, 9);
  const TrialRecord r2 = a.run_object_trial("ball", g, 9);
  EXPECT_EQ(r1.success, r2.success);
  EXPECT_EQ(r1.note, r2.note);
  EXPECT_LT((r1.grasp_in_scene.translation() - r2.grasp_in_scene.translation()).norm(), 1e-9);
}

// A one-view model of the cup placed with seed 3, with the top-down grasp
// the simulator plans for it, known in the view (= model) frame.
Result<learning::ObjectModel> one_view_cup_model(SimGraspTester& t) {
  auto placed = t.scenes().place("cup", 3);
  if (!placed) return placed.error();
  auto env = t.scenes().environment("cup");
  if (!env) return env.error();
  auto plan = sim::top_down_grasp_for(**env, "cup");
  if (!plan) return plan.error();
  learning::View v;
  v.id = 1;
  v.label = "cup";
  v.cloud = placed->cloud;
  v.grasps = {plan->grasp};
  auto models = learning::build_models({v}, learning::threshold_decision());
  if (!models) return models.error();
  if (models->size() != 1u) return make_error("internal", "one view gave several models");
  return models->front();
}

TEST(SimGraspTester, ModelGraspGoesThroughSegmentationAndRecognition) {
  SimGraspTester t(ten_objects());
  Result<learning::ObjectModel> model = one_view_cup_model(t);
  ASSERT_TRUE(model) << model.error().to_string();
  const learning::ObjectModel& m = *model;
  ASSERT_EQ(m.grasps.size(), 1u);
  // fresh poses: recognised, the grasp moved into the scene, picked up
  int ok = 0;
  for (std::uint64_t seed : {31, 32, 33}) {
    const TrialRecord r = t.run_model_trial(m, m.grasps[0], seed);
    EXPECT_TRUE(r.recognised) << r.note;
    ok += r.success;
  }
  EXPECT_GE(ok, 2);
  // a grasp far outside the model misses: a failed attempt
  learning::ModelGrasp far = m.grasps[0];
  far.pose_in_model.translation() += Eigen::Vector3d(0.25, 0.0, 0.0);
  const learning::GraspTrialResult miss = t.try_grasp(m, far, 31);
  EXPECT_FALSE(miss.success);
  // an unknown label has no simulated object
  learning::ObjectModel other = m;
  other.label = "unicorn";
  EXPECT_FALSE(t.object_for(other));
  EXPECT_FALSE(t.try_grasp(other, m.grasps[0], 1).executed);
}

TEST(SimGraspTester, RankedTrialExecutesTheFirstReachableGrasp) {
  SimGraspTester t(ten_objects());
  Result<learning::ObjectModel> model = one_view_cup_model(t);
  ASSERT_TRUE(model) << model.error().to_string();
  const learning::ObjectModel& m = *model;
  // the best-ranked grasp is 1.5 m behind the robot: no arm reaches it, so
  // the robot moves on to the next one instead of failing the trial
  learning::ModelGrasp out_of_reach = m.grasps[0];
  out_of_reach.pose_in_model.translation() += Eigen::Vector3d(-1.5, 0.0, 0.0);
  const TrialRecord r = t.run_ranked_trial(m, {out_of_reach, m.grasps[0]}, 31);
  EXPECT_TRUE(r.recognised) << r.note;
  EXPECT_TRUE(r.reachable) << r.note;
  EXPECT_TRUE(r.success) << r.note;
  EXPECT_EQ(t.stats().trials, 1) << "one placement, one trial";
  // only the unreachable grasp: a failed trial that says why
  const TrialRecord none = t.run_ranked_trial(m, {out_of_reach}, 31);
  EXPECT_FALSE(none.success);
  EXPECT_FALSE(none.reachable);
  EXPECT_NE(none.note.find("not reachable"), std::string::npos) << none.note;
}

TEST(SimGraspTester, PlacementRejectsUnknownObject) {
  TrialScenes s(ten_objects());
  auto r = s.place("unicorn", 1);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, "not_found");
}

// The simulator's hacky-sack ball (six meridian stripes, Kinect depth noise)
// is recognised at fresh poses by a model of eight of its views. Shape fits
// every turn of a ball; the colour yaw sweep finds the turn, and the turn
// found is kept when the 4-DOF ICP after it drifts off (the shape does not
// hold the yaw). Before that, 2 to 3 of every 10 evaluation trials of the
// crowd's ball ended "not recognised" in bench_evaluation (colour error 55
// to 65 at the ICP's turn), and 3 of these 60 queries.
TEST(SimGraspTester, TheStripedBallIsRecognisedAtFreshPoses) {
  SimGraspTester t(ten_objects());
  std::vector<learning::View> views;
  for (int k = 0; k < 8; ++k) {
    auto placed = t.scenes().place("ball", 100 + static_cast<std::uint64_t>(k));
    ASSERT_TRUE(placed) << placed.error().to_string();
    learning::View v;
    v.id = k + 1;
    v.label = "ball";
    v.cloud = placed->cloud;
    views.push_back(std::move(v));
  }
  auto models = learning::build_models(views, learning::threshold_decision());
  ASSERT_TRUE(models) << models.error().to_string();
  const learning::ObjectModel* largest = &models->front();
  for (const learning::ObjectModel& m : *models)
    if (m.member_views.size() > largest->member_views.size()) largest = &m;
  learning::Recognizer recognizer;
  ASSERT_TRUE(recognizer.add_model(*largest).ok());
  int known = 0;
  constexpr int kQueries = 60;
  for (int k = 0; k < kQueries; ++k) {
    auto placed = t.scenes().place("ball", 200 + static_cast<std::uint64_t>(k));
    ASSERT_TRUE(placed) << placed.error().to_string();
    auto r = recognizer.recognise(placed->cloud);
    ASSERT_TRUE(r) << r.error().to_string();
    known += r->known;
    EXPECT_LT(r->metrics.distance_error, 0.004) << "query " << k << ": the shape fits";
  }
  // 59 of these 60 are recognised; without keeping the swept turn 57 were
  EXPECT_GE(known, kQueries - 2);
  RecordProperty("recognised", known);
}

}  // namespace
}  // namespace grasplab::trials
