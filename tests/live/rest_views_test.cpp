// RestViews: which rest segmentation a pickup's demonstration cloud comes
// from when the object is hidden in the newest one.
#include "grasplab/live/rest_views.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace grasplab::live {
namespace {

sim::ObjectCluster cluster_of(const std::string& name, std::size_t points) {
  sim::ObjectCluster c;
  c.truth_object = name;
  c.segment.cloud.points.resize(points);
  return c;
}

sim::ObjectState at(const std::string& name, double x, double yaw_deg = 0) {
  sim::ObjectState o;
  o.name = name;
  o.pose.position = {x, 0.1, 0.75};
  const double h = 0.5 * yaw_deg * 3.14159265358979 / 180.0;
  o.pose.orientation = {std::cos(h), 0, 0, std::sin(h)};
  return o;
}

TEST(RestViews, AVisibleObjectTakesItsLargestClusterOfTheNewestSegmentation) {
  RestViews v;
  v.update({cluster_of("cup", 300), cluster_of("cup", 40), cluster_of("ball", 200)},
           {at("cup", 0.5), at("ball", 0.6)});
  ASSERT_NE(v.find("cup"), nullptr);
  EXPECT_EQ(v.find("cup")->cluster.segment.cloud.points.size(), 300u);
  EXPECT_DOUBLE_EQ(v.find("cup")->object.pose.position.x, 0.5);
  EXPECT_EQ(v.find("bowl"), nullptr);
  v.update({cluster_of("cup", 250)}, {at("cup", 0.5), at("ball", 0.6)});
  EXPECT_EQ(v.find("cup")->cluster.segment.cloud.points.size(), 250u);  // the newest
}

TEST(RestViews, AHiddenObjectKeepsItsViewUntilItMoves) {
  RestViews v;
  v.update({cluster_of("cup", 300), cluster_of("ball", 200)}, {at("cup", 0.5), at("ball", 0.6)});
  // the fingers hide the cup; it has not moved (1 mm, 1 degree): kept
  v.update({cluster_of("ball", 210)}, {at("cup", 0.501, 1.0), at("ball", 0.6)});
  ASSERT_NE(v.find("cup"), nullptr);
  EXPECT_EQ(v.find("cup")->cluster.segment.cloud.points.size(), 300u);
  EXPECT_DOUBLE_EQ(v.find("cup")->object.pose.position.x, 0.5);  // the pose of that view
  // hidden and pushed 2 cm: that view no longer shows it
  v.update({cluster_of("ball", 210)}, {at("cup", 0.52), at("ball", 0.6)});
  EXPECT_EQ(v.find("cup"), nullptr);
  // hidden and turned 10 degrees in place: dropped too
  v.update({}, {at("ball", 0.6, 10.0)});
  EXPECT_EQ(v.find("ball"), nullptr);
  v.update({cluster_of("cup", 120)}, {at("cup", 0.52)});
  ASSERT_NE(v.find("cup"), nullptr);
  v.clear();
  EXPECT_EQ(v.size(), 0u);
}

TEST(RestViews, AnEmptyClusterDoesNotCountAsVisible) {
  RestViews v;
  v.update({cluster_of("cup", 0)}, {at("cup", 0.5)});
  EXPECT_EQ(v.find("cup"), nullptr);
}

}  // namespace
}  // namespace grasplab::live
