#include "grasplab/live/rest_views.hpp"

#include "grasplab/core/eigen.hpp"

namespace grasplab::live {

void RestViews::update(const std::vector<sim::ObjectCluster>& clusters,
                       const std::vector<sim::ObjectState>& objects) {
  for (const sim::ObjectState& o : objects) {
    const sim::ObjectCluster* best = nullptr;
    for (const sim::ObjectCluster& c : clusters)
      if (c.truth_object == o.name && !c.segment.cloud.points.empty() &&
          (!best || c.segment.cloud.points.size() > best->segment.cloud.points.size()))
        best = &c;
    if (best) {
      views_[o.name] = RestView{*best, o};
      continue;
    }
    auto old = views_.find(o.name);
    if (old == views_.end()) continue;
    const Eigen::Isometry3d was = to_isometry(old->second.object.pose), now = to_isometry(o.pose);
    const double moved = (now.translation() - was.translation()).norm();
    const double turned = Eigen::AngleAxisd(was.linear().transpose() * now.linear()).angle();
    if (moved > kMaxMove || turned > kMaxTurn) views_.erase(old);
  }
}

const RestView* RestViews::find(const std::string& object) const {
  auto it = views_.find(object);
  return it == views_.end() ? nullptr : &it->second;
}

}  // namespace grasplab::live
