// RestViews: the newest rest view of each object on the table — its cluster
// from a table-top segmentation taken while the scene was at rest, and its
// pose at that capture — for the demonstration of a later pickup.
//
// An object hidden in the newest segmentation (a gripper's fingers around
// it just before the close) keeps its older view while it stays where it
// was (within 5 mm and 3 degrees); one that moved loses it, since that view
// no longer shows where it is.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "grasplab/sim/environment.hpp"

namespace grasplab::live {

struct RestView {
  sim::ObjectCluster cluster;  // the object's largest cluster in that segmentation
  sim::ObjectState object;     // its state at the capture
};

class RestViews {
 public:
  static constexpr double kMaxMove = 0.005;                           // m
  static constexpr double kMaxTurn = 3.0 * 3.14159265358979 / 180.0;  // rad

  // One segmentation: its clusters and every object's state at its capture.
  void update(const std::vector<sim::ObjectCluster>& clusters,
              const std::vector<sim::ObjectState>& objects);
  // The view of an object by name; null when none is valid.
  const RestView* find(const std::string& object) const;
  void clear() { views_.clear(); }
  std::size_t size() const { return views_.size(); }

 private:
  std::map<std::string, RestView> views_;
};

}  // namespace grasplab::live
