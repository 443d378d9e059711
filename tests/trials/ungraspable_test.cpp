// An object wider than the PR2 gripper's opening along both horizontal axes
// cannot be picked up as it lies on the table; why_gripper_cannot_hold says
// so, and the evaluation report quotes it when such an object has no learned
// grasps. Pinned two ways on a picture book (the sim's board book scaled
// x1.6: 24 x 12 x 4 cm): the geometric reason, and the simulator itself,
// where every kind of grasp a person could try on a flat box fails on fresh
// poses, while the same grasps lift the board book and the phone (flat boxes
// that fit the gripper one way), so the trials can succeed.
#include <gtest/gtest.h>

#include <map>
#include <string>

#include "grasplab/sim/pr2_kinematics.hpp"
#include "grasplab/trials/object_sets.hpp"
#include "grasplab/trials/sim_grasp_tester.hpp"

namespace grasplab::trials {
namespace {

using Iso = Eigen::Isometry3d;
using V3 = Eigen::Vector3d;

// Tool frame (x = approach, y = closing, z = x cross y) at `origin`, base_link.
Iso tool(const V3& approach, const V3& closing, const V3& origin) {
  Iso g = Iso::Identity();
  g.linear().col(0) = approach.normalized();
  g.linear().col(1) = closing.normalized();
  g.linear().col(2) = g.linear().col(0).cross(g.linear().col(1));
  g.translation() = origin;
  return g;
}

// Grasps on a flat box of half extents (hx, hy, hz) resting at `placed`
// (object frame: box centred at (0, 0, hz), z up or flipped): top-down
// across the short and the long side, a side grasp from the robot at mid
// height, a pinch of the near edge closing vertically, and a top-down grasp
// across a corner. All in base_link.
std::vector<std::pair<std::string, Iso>> flat_box_grasps(const PlacedObject& placed, double hx,
                                                         double hy, double hz) {
  const Iso& t = placed.object_to_base;
  const V3 centre = t * V3(0, 0, hz);
  auto horizontal = [](V3 v) {
    v.z() = 0;
    return v.normalized();
  };
  const V3 ax = horizontal(t.linear().col(0)), ay = horizontal(t.linear().col(1));
  const V3 down(0, 0, -1);
  const V3 to_object = horizontal(V3(centre.x(), centre.y(), 0));
  // the box edge facing the robot: the side whose outward normal points back
  const V3 n = std::abs(ax.dot(to_object)) > std::abs(ay.dot(to_object))
                   ? (ax.dot(to_object) > 0 ? -ax : ax)
                   : (ay.dot(to_object) > 0 ? -ay : ay);
  const double half_depth = std::abs(n.dot(ax)) > 0.5 ? hx : hy;
  const V3 edge = centre + n * (half_depth - 0.02);  // 2 cm in from the edge
  const V3 corner = centre + ax * (hx - 0.025) + ay * (hy - 0.025);
  return {
      {"top-down across the short side", tool(down, ay, centre)},
      {"top-down across the long side", tool(down, ax, centre)},
      {"side grasp at mid height", tool(to_object, V3::UnitZ().cross(to_object), centre)},
      {"pinch of the near edge, closing vertically", tool(-n, V3::UnitZ(), edge)},
      {"top-down across a corner", tool(down, (ax - ay).normalized(), corner)},
  };
}

Result<sim::ObjectSpec> picture_book() {
  auto book = object_by_name("book");
  if (!book) return book.error();
  return variant_of(*book, "picture_book", "picture book", 1.6, 0);
}

TEST(Ungraspable, APictureBookIsWiderThanTheGripperAlongBothHorizontalAxes) {
  auto big = picture_book();
  ASSERT_TRUE(big) << big.error().to_string();
  auto why = why_gripper_cannot_hold(*big);
  ASSERT_TRUE(why.has_value());
  EXPECT_NE(why->find("24.0 x 12.0 x"), std::string::npos) << *why;
  EXPECT_NE(why->find("9.0 cm opening"), std::string::npos) << *why;
  // not a blanket verdict: no object of the ten or of the 29 (the board book
  // and its notebook variant among them) has such a reason
  for (const sim::ObjectSpec& o : twenty_nine_objects())
    EXPECT_FALSE(why_gripper_cannot_hold(o).has_value()) << o.name;
}

TEST(Ungraspable, NoGraspLiftsThePictureBookWhileTheSameGraspsLiftTheBoardBookAndThePhone) {
  auto book = object_by_name("book");
  auto phone = object_by_name("phone");
  ASSERT_TRUE(book && phone);
  auto big = picture_book();
  ASSERT_TRUE(big) << big.error().to_string();
  SimGraspTester tester({*big, *book, *phone});
  struct Case {
    const char* object;
    double hx, hy, hz;  // half extents of the box, metres
  };
  std::map<std::string, int> lifts, tries;
  for (const Case& c : {Case{"picture_book", 0.12, 0.06, 0.02}, Case{"book", 0.075, 0.0375, 0.0125},
                        Case{"phone", 0.069, 0.0335, 0.006}})
    for (std::uint64_t seed : {31, 32}) {
      for (std::size_t k = 0; k < 5; ++k) {
        std::string name;
        auto planner = [&](const PlacedObject& placed, sim::Environment&) {
          auto grasps = flat_box_grasps(placed, c.hx, c.hy, c.hz);
          name = grasps[k].first;
          return std::vector<Iso>{grasps[k].second};
        };
        const TrialRecord rec = tester.run_planned_trial(c.object, planner, seed);
        ASSERT_TRUE(rec.placed) << rec.note;
        ++tries[c.object];
        lifts[c.object] += rec.success;
        if (std::string(c.object) == "picture_book") {
          EXPECT_FALSE(rec.success)
              << "the picture book lifted by: " << name << " (seed " << seed << ")";
        }
      }
    }
  EXPECT_EQ(tries["picture_book"], 10);
  EXPECT_GE(lifts["book"], 2) << "top-down across the board book's short side lifts it";
  EXPECT_GE(lifts["phone"], 2) << "the grasps are real: top-down across the phone lifts it";
}

}  // namespace
}  // namespace grasplab::trials
