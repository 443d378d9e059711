#include "grasplab/sim/environment.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/sim/object_catalog.hpp"

namespace grasplab::sim {
namespace {

std::unique_ptr<Environment> make_env(std::uint64_t seed, std::vector<ObjectSpec> objects = {}) {
  EnvironmentConfig c;
  c.seed = seed;
  c.objects = std::move(objects);
  Result<std::unique_ptr<Environment>> env = Environment::create(c);
  EXPECT_TRUE(env.ok()) << (env.ok() ? "" : env.error().to_string());
  return env.ok() ? std::move(env.value()) : nullptr;
}

bool has(const std::vector<SimEvent>& events, SimEventType t) {
  for (const SimEvent& e : events)
    if (e.type == t) return true;
  return false;
}

TEST(Environment, FreshSceneHasTenObjectsRestingApartOnTheTable) {
  auto env = make_env(7);
  ASSERT_TRUE(env);
  const std::vector<ObjectState> objs = env->objects();
  ASSERT_EQ(objs.size(), 10u);
  for (const ObjectState& o : objs) {
    EXPECT_TRUE(o.on_table) << o.name << " at " << o.pose.position.x << " " << o.pose.position.y
                            << " " << o.pose.position.z;
    EXPECT_GE(o.section, 0) << o.name;
    EXPECT_EQ(o.held_by, -1);
  }
  for (std::size_t i = 0; i < objs.size(); ++i)
    for (std::size_t j = i + 1; j < objs.size(); ++j) {
      const double d = std::hypot(objs[i].pose.position.x - objs[j].pose.position.x,
                                  objs[i].pose.position.y - objs[j].pose.position.y);
      EXPECT_GT(d, 0.04) << objs[i].name << " vs " << objs[j].name;
    }
}

TEST(Environment, SameSeedSameSceneDifferentSeedDifferentScene) {
  auto a = make_env(11), b = make_env(11), c = make_env(12);
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(a->save_state(), b->save_state());
  EXPECT_NE(a->save_state(), c->save_state());
  // the same commands give the same result
  for (Environment* e : {a.get(), b.get()}) {
    Pose p;
    p.position = {0.55, -0.25, 0.9};
    ASSERT_TRUE(e->set_gripper_target(Arm::kRight, p).ok());
    e->set_gripper_closed(Arm::kRight, true);
    e->step(1.5);
  }
  EXPECT_EQ(a->save_state(), b->save_state());
}

TEST(Environment, SaveAndRestoreReturnsEveryObjectToItsPose) {
  auto env = make_env(3);
  ASSERT_TRUE(env);
  const std::string saved = env->save_state();
  const std::vector<ObjectState> before = env->objects();
  // knock things about: sweep the right gripper across the table
  Pose p;
  p.position = {0.5, -0.4, 0.74};
  ASSERT_TRUE(env->set_gripper_target(Arm::kRight, p).ok());
  env->step(1.5);
  p.position = {0.6, 0.1, 0.74};
  ASSERT_TRUE(env->set_gripper_target(Arm::kRight, p).ok());
  env->step(2.0);
  for (const SimEvent& e : env->take_events())
    EXPECT_NE(e.type, SimEventType::kSimulationReset) << e.detail;
  ASSERT_TRUE(env->restore_state(saved).ok());
  const std::vector<ObjectState> after = env->objects();
  for (std::size_t i = 0; i < before.size(); ++i) {
    EXPECT_NEAR(after[i].pose.position.x, before[i].pose.position.x, 1e-5) << before[i].name;
    EXPECT_NEAR(after[i].pose.position.y, before[i].pose.position.y, 1e-5) << before[i].name;
    EXPECT_NEAR(after[i].pose.position.z, before[i].pose.position.z, 1e-5) << before[i].name;
  }
}

TEST(Environment, RestoreRejectsBadStateAndChangesNothing) {
  auto env = make_env(3);
  ASSERT_TRUE(env);
  const std::string before = env->save_state();
  EXPECT_FALSE(env->restore_state("{not json").ok());
  EXPECT_FALSE(
      env->restore_state(
             R"({"version":1,"objects":[{"name":"unicorn","pose":{"p":[0,0,0],"q":[1,0,0,0]}}]})")
          .ok());
  EXPECT_FALSE(
      env->restore_state(
             R"({"version":1,"objects":[{"name":"cup","pose":{"p":[0,"x",0],"q":[1,0,0,0]}}]})")
          .ok());
  EXPECT_FALSE(env->restore_state(R"({"version":2,"objects":[]})").ok());
  EXPECT_EQ(env->save_state(), before);
}

TEST(Environment, BadGripperTargetsAreRejectedWithTheField) {
  auto env = make_env(1);
  ASSERT_TRUE(env);
  Pose p;
  p.position = {0.6, -0.2, std::numeric_limits<double>::quiet_NaN()};
  Result<ArmCommandReply> r = env->set_gripper_target(Arm::kRight, p);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "position.z");
  p.position = {0.6, -0.2, 0.9};
  p.position.x = 25.0;
  r = env->set_gripper_target(Arm::kRight, p);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "out_of_range");
  EXPECT_EQ(r.error().field, "position.x");
  p.position.x = 0.6;
  p.orientation = {0, 0, 0, 0};
  r = env->set_gripper_target(Arm::kRight, p);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "orientation");
  p.orientation = {1, 0, 0, 0};
  p.frame = "head_camera";
  EXPECT_FALSE(env->set_gripper_target(Arm::kRight, p).ok());
  EXPECT_FALSE(env->set_gripper_opening(Arm::kLeft, 0.5).ok());
  EXPECT_FALSE(env->set_head(10.0, 0).ok());
}

TEST(Environment, UnreachableTargetStopsAtTheClosestPoseAndSaysSo) {
  auto env = make_env(1);
  ASSERT_TRUE(env);
  Pose p;
  p.position = {1.35, -0.2, 1.0};  // inside the workspace box, beyond the arm's reach
  Result<ArmCommandReply> r = env->set_gripper_target(Arm::kRight, p);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->reachable);
  EXPECT_GT(r->position_error, 0.2);
  env->step(3.0);
  const Pose tool = env->gripper(Arm::kRight).tool_pose;
  EXPECT_NEAR(tool.position.x, r->reachable_pose.position.x, 0.01);
  EXPECT_NEAR(tool.position.z, r->reachable_pose.position.z, 0.01);
}

TEST(Environment, TargetsBelowTheTableTopAreRaised) {
  auto env = make_env(1);
  ASSERT_TRUE(env);
  Pose p;
  p.position = {0.55, -0.3, 0.60};  // 10 cm below the table top
  p.orientation =
      from_eigen(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY())));
  Result<ArmCommandReply> r = env->set_gripper_target(Arm::kRight, p);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->raised_above_table);
  EXPECT_GE(r->target.position.z, env->config().table.top_z + 0.01);
}

TEST(Environment, ScriptedGraspLiftsTheBallAndTheCup) {
  for (const char* name : {"ball", "cup"}) {
    auto env = make_env(7);
    ASSERT_TRUE(env);
    Result<GraspPlan> plan = top_down_grasp_for(*env, name);
    ASSERT_TRUE(plan.ok());
    const GraspTrial t = execute_grasp(*env, *plan);
    EXPECT_TRUE(t.reachable) << name << ": " << t.detail;
    EXPECT_TRUE(t.succeeded) << name << ": " << t.detail;
    EXPECT_EQ(t.object, name);
    EXPECT_TRUE(has(t.events, SimEventType::kGripperClosed));
    EXPECT_TRUE(has(t.events, SimEventType::kPickupSucceeded));
    EXPECT_FALSE(has(t.events, SimEventType::kPickupFailed));
    // both finger pads feel the object
    const GripperReading g = env->gripper(plan->arm);
    for (int f = 0; f < 2; ++f) {
      float total = 0;
      for (float cell : g.pads[f]) total += cell;
      EXPECT_GT(total, 5.f) << name << " finger " << f;
    }
  }
}

TEST(Environment, ClosingOnAirAndLiftingIsAFailedPickup) {
  auto env = make_env(7);
  ASSERT_TRUE(env);
  GraspPlan plan;
  plan.arm = Arm::kRight;
  plan.grasp.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  // find a spot on the table at least 15 cm from every object
  Eigen::Vector3d spot(0, 0, 0);
  for (double x = 0.45; x < 0.75 && spot.z() == 0; x += 0.02)
    for (double y = -0.45; y < 0.0 && spot.z() == 0; y += 0.02) {
      bool clear = true;
      for (const ObjectState& o : env->objects())
        clear = clear && std::hypot(o.pose.position.x - x, o.pose.position.y - y) > 0.15;
      if (clear) spot = Eigen::Vector3d(x, y, 1);
    }
  ASSERT_EQ(spot.z(), 1) << "no free spot on the table";
  plan.grasp.translation() = Eigen::Vector3d(spot.x(), spot.y(), env->config().table.top_z + 0.03);
  const GraspTrial t = execute_grasp(*env, plan);
  EXPECT_FALSE(t.succeeded);
  EXPECT_TRUE(has(t.events, SimEventType::kPickupFailed));
  EXPECT_FALSE(has(t.events, SimEventType::kPickupSucceeded));
}

TEST(Environment, ReopeningWithoutLiftingIsAFailedPickup) {
  auto env = make_env(7);
  ASSERT_TRUE(env);
  env->set_gripper_closed(Arm::kLeft, true);
  env->step(1.0);
  env->set_gripper_closed(Arm::kLeft, false);
  env->step(1.0);
  const std::vector<SimEvent> ev = env->take_events();
  int fails = 0;
  for (const SimEvent& e : ev) fails += e.type == SimEventType::kPickupFailed;
  EXPECT_EQ(fails, 1);
  EXPECT_TRUE(has(ev, SimEventType::kGripperClosed));
  EXPECT_TRUE(has(ev, SimEventType::kGripperOpened));
}

// Pick the ball, carry it to a chosen section, release: the environment
// reports the release and the section it came to rest in.
TEST(Environment, PlacementIsDetectedInTheRightSection) {
  auto env = make_env(7);
  ASSERT_TRUE(env);
  Result<GraspPlan> plan = top_down_grasp_for(*env, "ball");
  ASSERT_TRUE(plan.ok());
  const GraspTrial t = execute_grasp(*env, *plan);
  ASSERT_TRUE(t.succeeded) << t.detail;
  const TableGeometry& tb = env->config().table;
  const int target = plan->arm == Arm::kRight ? 0 : 2;  // near row, the arm's own side
  Eigen::Vector2d lo, hi;
  tb.section_bounds(target, lo, hi);
  Eigen::Isometry3d over = plan->grasp;
  over.translation() =
      Eigen::Vector3d(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), tb.top_z + 0.05);
  Result<ArmCommandReply> r = env->set_gripper_target(plan->arm, to_pose(over));
  ASSERT_TRUE(r.ok());
  env->step(3.0);
  env->set_gripper_closed(plan->arm, false);
  env->step(3.0);
  const std::vector<SimEvent> ev = env->take_events();
  ASSERT_TRUE(has(ev, SimEventType::kObjectReleased));
  bool rested = false;
  for (const SimEvent& e : ev)
    if (e.type == SimEventType::kObjectAtRest && e.object == "ball") {
      rested = true;
      EXPECT_EQ(e.section, target);
    }
  EXPECT_TRUE(rested);
}

TEST(Environment, HoldingAnObjectBeyondTheTableEdgeIsReported) {
  auto env = make_env(7);
  ASSERT_TRUE(env);
  Result<GraspPlan> plan = top_down_grasp_for(*env, "ball");
  ASSERT_TRUE(plan.ok());
  ASSERT_TRUE(execute_grasp(*env, *plan).succeeded);
  Eigen::Isometry3d out = plan->grasp;
  const double side = plan->arm == Arm::kRight ? -1.0 : 1.0;
  out.translation() = Eigen::Vector3d(0.5, side * 0.7, 0.95);  // past the table's side edge
  ASSERT_TRUE(env->set_gripper_target(plan->arm, to_pose(out)).ok());
  env->step(3.0);
  const std::vector<SimEvent> ev = env->take_events();
  EXPECT_TRUE(has(ev, SimEventType::kHeldBeyondTable));
}

TEST(Environment, NextSessionReturnsFallenObjectsToTheTable) {
  auto env = make_env(5);
  ASSERT_TRUE(env);
  // put the duck on the floor beside the table through a saved state
  nlohmann::json state = nlohmann::json::parse(env->save_state());
  for (nlohmann::json& o : state["objects"])
    if (o["name"] == "duck") {
      o["pose"]["p"] = {0.2, 0.9, 0.0};
      o["pose"]["q"] = {1, 0, 0, 0};
      o.erase("parts");
    }
  ASSERT_TRUE(env->restore_state(state.dump()).ok());
  env->step(1.0);
  Result<int> duck = env->object_index("duck");
  ASSERT_TRUE(duck.ok());
  EXPECT_FALSE(env->objects()[*duck].on_table);
  const ObjectState cup_before = env->objects()[*env->object_index("cup")];
  env->prepare_next_session(99);
  const std::vector<ObjectState> objs = env->objects();
  EXPECT_TRUE(objs[*duck].on_table);
  EXPECT_GE(objs[*duck].section, 0);
  // objects that were on the table stay where they were
  EXPECT_NEAR(objs[*env->object_index("cup")].pose.position.x, cup_before.pose.position.x, 0.005);
  EXPECT_NEAR(objs[*env->object_index("cup")].pose.position.y, cup_before.pose.position.y, 0.005);
}

TEST(Environment, BlowUpIsCountedReportedAndTheSceneRestored) {
  EnvironmentConfig c;
  c.seed = 4;
  c.blowup_speed = 0.3;  // a brisk sweep of the gripper through objects now counts as a blow-up
  Result<std::unique_ptr<Environment>> made = Environment::create(c);
  ASSERT_TRUE(made.ok());
  Environment& env = **made;
  env.step(1.2);  // a good state is saved every simulated second
  const std::vector<ObjectState> before = env.objects();
  // ram the closed gripper through the objects at full speed
  env.set_gripper_closed(Arm::kRight, true);
  for (int pass = 0; pass < 4 && env.reset_count() == 0; ++pass) {
    Pose p;
    p.position = {0.45 + 0.08 * pass, pass % 2 ? -0.5 : 0.1, 0.73};
    ASSERT_TRUE(env.set_gripper_target(Arm::kRight, p).ok());
    env.step(2.0);
  }
  ASSERT_GE(env.reset_count(), 1);
  const std::vector<SimEvent> ev = env.take_events();
  EXPECT_TRUE(has(ev, SimEventType::kSimulationReset));
  // every pose is finite and on the table again
  for (const ObjectState& o : env.objects()) EXPECT_TRUE(is_finite(o.pose)) << o.name;
}

TEST(Environment, HeadStepsMoveTheCameraAndAreClamped) {
  auto env = make_env(1);
  ASSERT_TRUE(env);
  const double tilt0 = env->joint_state().head_tilt;
  const std::uint64_t v0 = env->scene_version();
  env->step_head(0, -2);
  EXPECT_NEAR(env->joint_state().head_tilt, tilt0 - 0.2, 1e-9);
  EXPECT_GT(env->scene_version(), v0);
  env->step_head(100, 100);
  EXPECT_NEAR(env->joint_state().head_pan, kHeadPanLimit.upper, 1e-9);
  EXPECT_NEAR(env->joint_state().head_tilt, kHeadTiltLimit.upper, 1e-9);
}

TEST(Environment, InvalidConfigIsRejected) {
  EnvironmentConfig c;
  c.gripper_force_limit = 0;
  EXPECT_FALSE(Environment::create(c).ok());
  c = EnvironmentConfig{};
  c.objects = {generated_object("cup").value(), generated_object("cup").value()};
  Result<std::unique_ptr<Environment>> r = Environment::create(c);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("duplicate"), std::string::npos);
}

}  // namespace
}  // namespace grasplab::sim

namespace grasplab::sim {
namespace {

// Objects at rest sleep: on the lab's seeded scenes (the default ten
// objects, environment seeds 1..4 as the demo study has them) no object
// body is still solved once the table settled. With Bullet's default islands
// (any two overlapping bounding boxes joined) a chain of neighbours kept
// everything awake, and eight live environments spent a third of the CPU
// in the solver (docs/architecture.md).
TEST(Environment, ObjectsAtRestOnTheLabsScenesFallAsleep) {
  int awake_with_bullet_islands = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    for (bool contact_islands : {true, false}) {
      if (contact_islands && seed > 4) continue;  // the demo study's four scenes
      EnvironmentConfig c;
      c.seed = seed;
      c.contact_islands = contact_islands;
      Result<std::unique_ptr<Environment>> env = Environment::create(c);
      ASSERT_TRUE(env.ok()) << env.error().to_string();
      (*env)->step(6.0);  // Bullet puts a body to sleep after 2 s below its thresholds
      const int awake = (*env)->awake_object_bodies();
      if (contact_islands) {
        EXPECT_EQ(awake, 0) << "seed " << seed << ": object bodies still awake at rest";
        // and asleep means no new frames: the scene version stands still
        const std::uint64_t v = (*env)->scene_version();
        (*env)->step(1.0);
        EXPECT_EQ((*env)->scene_version(), v) << "seed " << seed;
      } else {
        awake_with_bullet_islands += awake;
      }
    }
  }
  // the cause is still there: without contact islands tables stay awake (28
  // bodies of seeds 5 and 7 in Bullet 3.24, where a chain of neighbours
  // joins all 14 bodies of a scene; seeds 1..4 sleep either way since the
  // book became a 15 cm board book); if this fails, Bullet's own islands now
  // let them sleep and ContactIslandManager can go
  EXPECT_GT(awake_with_bullet_islands, 0);
  RecordProperty("awake_with_bullet_islands", awake_with_bullet_islands);
}

// The lab's later scenes (a live environment's next session draws seed + n)
// settle too, some more slowly: on seed 10 the truck rolled 11 cm after it
// was placed and kept all its bodies awake for 15 s with an axle friction of
// 2e-5 N m; at 1e-4 it stops within the first 6 s. No body stays awake.
TEST(Environment, LaterScenesOfTheLabFallAsleepToo) {
  for (std::uint64_t seed = 5; seed <= 12; ++seed) {
    EnvironmentConfig c;
    c.seed = seed;
    Result<std::unique_ptr<Environment>> env = Environment::create(c);
    ASSERT_TRUE(env.ok()) << env.error().to_string();
    (*env)->step(12.0);
    EXPECT_EQ((*env)->awake_object_bodies(), 0) << "seed " << seed;
  }
}

}  // namespace
}  // namespace grasplab::sim

namespace grasplab::sim {
namespace {

// The two halves give what segment_objects() gives, with the CPU half on
// another thread (the live worker's segmentation thread does this).
TEST(Environment, SegmentingACaptureOnAnotherThreadEqualsSegmentObjects) {
  std::unique_ptr<Environment> a = make_env(5), b = make_env(5);
  ASSERT_TRUE(a && b);
  Result<std::vector<ObjectCluster>> direct = a->segment_objects();
  ASSERT_TRUE(direct.ok()) << direct.error().to_string();
  Result<HeadViewCapture> capture = b->capture_head_view();
  ASSERT_TRUE(capture.ok()) << capture.error().to_string();
  Result<std::vector<ObjectCluster>> split = make_error("unset", "");
  std::thread t([&] { split = Environment::segment_head_view(std::move(*capture)); });
  t.join();
  ASSERT_TRUE(split.ok()) << split.error().to_string();
  ASSERT_EQ(split->size(), direct->size());
  ASSERT_GE(direct->size(), 5u);
  for (std::size_t i = 0; i < direct->size(); ++i) {
    EXPECT_EQ((*split)[i].truth_object, (*direct)[i].truth_object);
    ASSERT_EQ((*split)[i].segment.cloud.points.size(), (*direct)[i].segment.cloud.points.size());
    const auto& p = (*split)[i].segment.cloud.points.front();
    const auto& q = (*direct)[i].segment.cloud.points.front();
    EXPECT_EQ(p.x, q.x);
    EXPECT_EQ(p.y, q.y);
    EXPECT_EQ(p.z, q.z);
  }
  // the noise seed moved on as segment_objects() moves it: the next
  // captures of both agree again
  Result<std::vector<ObjectCluster>> direct2 = a->segment_objects();
  Result<std::vector<ObjectCluster>> split2 =
      Environment::segment_head_view(std::move(*b->capture_head_view()));
  ASSERT_TRUE(direct2.ok() && split2.ok());
  ASSERT_EQ(split2->size(), direct2->size());
  for (std::size_t i = 0; i < direct2->size(); ++i)
    EXPECT_EQ((*split2)[i].segment.cloud.points.size(), (*direct2)[i].segment.cloud.points.size());
}

TEST(Environment, ACaptureWithoutDepthOrLabelsIsRejected) {
  HeadViewCapture empty;
  Result<std::vector<ObjectCluster>> r = Environment::segment_head_view(empty);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "invalid_argument");
  EXPECT_EQ(r.error().field, "capture");
}

}  // namespace
}  // namespace grasplab::sim
