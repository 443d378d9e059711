// Non-visual object properties change what a grasp does: the physics, not
// a rule, decides. Each test compares two grasps of one object over seeds.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/sim/object_catalog.hpp"

namespace grasplab::sim {
namespace {

// A scene with just `object`, resting upright in easy reach of the right
// arm with a yaw that varies with the seed.
std::unique_ptr<Environment> make_env(std::uint64_t seed, const char* object) {
  EnvironmentConfig c;
  c.seed = seed;
  c.objects = {generated_object(object).value()};
  Result<std::unique_ptr<Environment>> env = Environment::create(c);
  EXPECT_TRUE(env.ok());
  if (!env.ok()) return nullptr;
  nlohmann::json state = nlohmann::json::parse((*env)->save_state());
  const double yaw = 0.9 * static_cast<double>(seed);
  state["objects"][0]["pose"] = {{"p", {0.55, -0.25, 0.7005}},
                                 {"q", {std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)}}};
  state["objects"][0].erase("parts");
  EXPECT_TRUE((*env)->restore_state(state.dump()).ok());
  (*env)->step(0.5);
  return std::move(env.value());
}

// A horizontal grasp from the robot's side: approach along +x, close along y.
GraspPlan side_grasp(const Environment& env, const char* object, double height_above_table) {
  const ObjectState o = env.objects()[*env.object_index(object)];
  GraspPlan plan;
  plan.arm = o.pose.position.y >= 0 ? Arm::kLeft : Arm::kRight;
  plan.grasp = Eigen::Isometry3d::Identity();
  plan.grasp.translation() = Eigen::Vector3d(o.pose.position.x, o.pose.position.y,
                                             env.config().table.top_z + height_above_table);
  return plan;
}

bool has(const GraspTrial& t, SimEventType type) {
  for (const SimEvent& e : t.events)
    if (e.type == type) return true;
  return false;
}

TEST(PropertyObjects, SlipperyBottleBodyFailsMoreOftenThanItsNeck) {
  int body = 0, neck = 0;
  const int seeds = 4;
  for (int s = 1; s <= seeds; ++s) {
    auto env = make_env(s, "bottle");
    ASSERT_TRUE(env);
    body += execute_grasp(*env, side_grasp(*env, "bottle", 0.08)).succeeded;
    env = make_env(s, "bottle");
    Result<GraspPlan> top = top_down_grasp_for(*env, "bottle");  // the grippy neck / cap
    ASSERT_TRUE(top.ok());
    neck += execute_grasp(*env, *top).succeeded;
  }
  EXPECT_GE(neck, seeds - 1) << "neck " << neck << " body " << body;
  EXPECT_LE(body, 1) << "neck " << neck << " body " << body;
}

TEST(PropertyObjects, HammerSlipsWhenHeldFarFromItsBalancePoint) {
  const ObjectSpec hammer = generated_object("hammer").value();
  // object frame x runs along the handle; the centre of mass is near the head
  const double com_x = hammer.com.x;
  const ObjectExtent e = object_extent(hammer);
  const double centre_x = 0.5 * (e.min.x + e.max.x);
  int near = 0, far = 0;
  const int seeds = 4;
  for (int s = 1; s <= seeds; ++s) {
    auto env = make_env(s, "hammer");
    ASSERT_TRUE(env);
    // offsets along the long axis are measured from the footprint centre;
    // the long axis' sign in the world is that of the object's x axis
    // just on the handle side of the balance point (the head is too wide to straddle)
    Result<GraspPlan> at_com = top_down_grasp_for(*env, "hammer", com_x - 0.025 - centre_x);
    ASSERT_TRUE(at_com.ok());
    near += execute_grasp(*env, *at_com).succeeded;
    env = make_env(s, "hammer");
    Result<GraspPlan> at_end = top_down_grasp_for(*env, "hammer", (e.min.x + 0.02) - centre_x);
    ASSERT_TRUE(at_end.ok());
    far += execute_grasp(*env, *at_end).succeeded;
  }
  EXPECT_GE(near, seeds - 1) << "near " << near << " far " << far;
  EXPECT_LE(far, 1) << "near " << near << " far " << far;
}

TEST(PropertyObjects, ToyHatComesOffButTheBodyLifts) {
  auto env = make_env(3, "toy");
  ASSERT_TRUE(env);
  Result<GraspPlan> hat = top_down_grasp_for(*env, "toy");  // top: the hat
  ASSERT_TRUE(hat.ok());
  const GraspTrial by_hat = execute_grasp(*env, *hat);
  EXPECT_FALSE(by_hat.succeeded) << by_hat.detail;
  EXPECT_TRUE(has(by_hat, SimEventType::kPartDetached));
  env = make_env(3, "toy");
  const GraspTrial by_body = execute_grasp(*env, side_grasp(*env, "toy", 0.05));
  EXPECT_TRUE(by_body.succeeded) << by_body.detail;
  EXPECT_FALSE(has(by_body, SimEventType::kPartDetached));
}

TEST(PropertyObjects, FlowerBreaksWhenSqueezedButThePotLifts) {
  auto env = make_env(3, "flower");
  ASSERT_TRUE(env);
  Result<GraspPlan> blossom = top_down_grasp_for(*env, "flower");
  ASSERT_TRUE(blossom.ok());
  const GraspTrial t = execute_grasp(*env, *blossom);
  EXPECT_FALSE(t.succeeded) << t.detail;
  EXPECT_TRUE(has(t, SimEventType::kObjectBroken));
  env = make_env(3, "flower");
  const GraspTrial pot = execute_grasp(*env, side_grasp(*env, "flower", 0.04));
  EXPECT_TRUE(pot.succeeded) << pot.detail;
  EXPECT_FALSE(has(pot, SimEventType::kObjectBroken));
}

// A truck nudged from behind keeps rolling on its free wheels: it travels
// well beyond the 3 cm the gripper pushed it.
TEST(PropertyObjects, TruckWheelsTurnFreely) {
  auto env = make_env(2, "truck");
  ASSERT_TRUE(env);
  // turn the truck to face +y, with room to roll
  nlohmann::json state = nlohmann::json::parse(env->save_state());
  const double s = std::sqrt(0.5);
  state["objects"][0]["pose"] = {{"p", {0.55, -0.25, 0.7005}}, {"q", {s, 0, 0, s}}};
  state["objects"][0].erase("parts");
  ASSERT_TRUE(env->restore_state(state.dump()).ok());
  env->step(0.5);
  const ObjectState before = env->objects()[0];
  const Eigen::Vector3d fwd(0, 1, 0);
  Eigen::Isometry3d push = Eigen::Isometry3d::Identity();
  push.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  push.translation() = to_eigen(before.pose.position) - 0.09 * fwd + Eigen::Vector3d(0, 0, 0.04);
  env->set_gripper_closed(Arm::kRight, true);
  Eigen::Isometry3d high = push;
  high.translation().z() += 0.2;
  ASSERT_TRUE(env->set_gripper_target(Arm::kRight, to_pose(high)).ok());
  env->step(2.5);
  ASSERT_TRUE(env->set_gripper_target(Arm::kRight, to_pose(push)).ok());
  env->step(1.5);
  const double start = env->objects()[0].pose.position.y;
  push.translation() += 0.05 * fwd;  // touches at ~2 cm, then pushes ~3 cm
  ASSERT_TRUE(env->set_gripper_target(Arm::kRight, to_pose(push)).ok());
  env->step(1.0);
  ASSERT_TRUE(env->set_gripper_target(Arm::kRight, to_pose(high)).ok());
  env->step(1.0);
  const ObjectState after = env->objects()[0];
  EXPECT_GT(after.pose.position.y - start, 0.06) << "the truck did not roll on";
  EXPECT_NEAR(after.pose.position.x, before.pose.position.x, 0.05);
}

}  // namespace
}  // namespace grasplab::sim
