#include "grasplab/trials/object_sets.hpp"

#include <gtest/gtest.h>

#include <set>

#include "grasplab/sim/object_catalog.hpp"

namespace grasplab::trials {
namespace {

TEST(ObjectSets, TwentyNineDistinctObjectsThatFitTheGripper) {
  const auto objects = twenty_nine_objects();
  ASSERT_EQ(objects.size(), 29u);
  std::set<std::string> names, labels;
  for (const auto& o : objects) {
    names.insert(o.name);
    labels.insert(o.label);
    const sim::ObjectExtent e = sim::object_extent(o);
    const double narrow = std::min({e.max.x - e.min.x, e.max.y - e.min.y, e.max.z - e.min.z});
    // the basket is grasped by its handle
    if (o.name != "basket") {
      EXPECT_LE(narrow, 0.0901) << o.name << " is too wide for the PR2 gripper every way";
    }
    EXPECT_GT(narrow, 0.005) << o.name;
  }
  EXPECT_EQ(names.size(), 29u);
  EXPECT_EQ(labels.size(), 29u);
  EXPECT_EQ(ten_objects().size(), 10u);
  EXPECT_TRUE(object_by_label("cereal_box"));
  EXPECT_FALSE(object_by_name("no_such_thing"));
}

TEST(ObjectSets, VariantIsScaledAndRecoloured) {
  auto cup = sim::generated_object("cup");
  ASSERT_TRUE(cup);
  auto v = variant_of(*cup, "big_cup", "big cup", 1.5, 5, 1.0);
  ASSERT_TRUE(v) << v.error().to_string();
  const auto e0 = sim::object_extent(*cup), e1 = sim::object_extent(*v);
  EXPECT_NEAR(e1.max.z - e1.min.z, 1.5 * (e0.max.z - e0.min.z), 1e-6);
  EXPECT_NEAR(v->parts[0].mass, cup->parts[0].mass * 1.5 * 1.5 * 1.5, 1e-12);
  // channels reversed: the cup's blue becomes red
  const auto& c0 = cup->parts[0].visual.colors;
  const auto& c1 = v->parts[0].visual.colors;
  ASSERT_EQ(c0.size(), c1.size());
  EXPECT_EQ(c1[0], c0[2]);
  EXPECT_EQ(c1[2], c0[0]);
}

TEST(ObjectSets, VariantRejectsBadParameters) {
  auto cup = sim::generated_object("cup");
  ASSERT_TRUE(cup);
  EXPECT_EQ(variant_of(*cup, "a", "a", 10.0, 0).error().field, "scale");
  EXPECT_EQ(variant_of(*cup, "a", "a", 1.0, 6).error().field, "permutation");
  EXPECT_EQ(variant_of(*cup, "a", "a", 1.0, 0, 0.0).error().field, "brightness");
  EXPECT_EQ(variant_of(*cup, "", "a", 1.0, 0).error().field, "name");
}

}  // namespace
}  // namespace grasplab::trials
