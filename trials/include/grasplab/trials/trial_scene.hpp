// Fresh random placements of one object on the simulated table, for grasp
// trials and simulated data sets. One sim::Environment per object holds
// that object alone; it is built once and every placement restores its
// saved state with the object moved, so a trial costs physics, rendering
// and segmentation but no scene construction.
//
// Frames: base_link (x forward, y left, z up, metres). Not thread-safe: one
// TrialScenes per thread (each Environment owns an OSMesa context bound to
// the thread that first renders it).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/sim/object_spec.hpp"

namespace grasplab::trials {

struct TrialSceneParams {
  // region of the object's centre on the table (base_link, m): in front of
  // the robot, reachable by both arms and inside the head camera's view
  double x_min = 0.45, x_max = 0.66;
  double y_min = -0.22, y_max = 0.22;
  double settle_seconds = 0.6;  // physics after placing, s (0 .. 5)
  std::uint64_t environment_seed = 11;
  std::size_t min_cluster_points = 40;  // a smaller segmentation is a failed view
  int cloud_stride = 1;                 // head depth pixel stride (1 .. 8)
  // flat objects (height under 35 % of the narrower footprint side: the
  // book, the phone) lie on either face with equal chance, as the lab's
  // scenes place them; false = always the face they settled on at creation
  bool either_face = true;
  // each placement draws how the object lies by its description's `resting`
  // rule (upright, a stable face by frequency, or a free drop:
  // sim::draw_resting_tilt), then a uniform yaw; either_face is not used.
  // false = the settled upright pose turned about z (the paper's scenes)
  bool varied_poses = false;
};

struct PlacedObject {
  std::string object;
  Eigen::Isometry3d object_to_base = Eigen::Isometry3d::Identity();  // truth after settling
  PointCloud cloud;           // segmented head-camera cluster (base_link)
  double truth_fraction = 0;  // share of the cluster's points on the object
  double place_ms = 0;        // wall time: restore + settle
  double segment_ms = 0;      // wall time: render depth + segmentation
};

class TrialScenes {
 public:
  explicit TrialScenes(std::vector<sim::ObjectSpec> objects, TrialSceneParams params = {});
  ~TrialScenes();
  TrialScenes(const TrialScenes&) = delete;
  TrialScenes& operator=(const TrialScenes&) = delete;

  // Puts `object` alone on the table at a fresh random resting pose drawn
  // from `seed` (uniform in the region, uniform yaw; with varied_poses also
  // how it lies), lets it settle, then
  // segments the head camera's depth. Errors: not_found (object not in the
  // set), placement_failed (it rolled off, or segmentation found no cluster
  // of min_cluster_points), the simulator's errors.
  Result<PlacedObject> place(const std::string& object, std::uint64_t seed);

  // The environment of `object` (built on first use). Errors as create().
  Result<sim::Environment*> environment(const std::string& object);
  const sim::ObjectSpec* spec(const std::string& object) const;
  const std::vector<sim::ObjectSpec>& objects() const { return objects_; }
  const TrialSceneParams& params() const { return params_; }

 private:
  struct Scene {
    std::unique_ptr<sim::Environment> env;
    Eigen::Isometry3d rest = Eigen::Isometry3d::Identity();  // settled pose at creation
  };
  std::vector<sim::ObjectSpec> objects_;
  TrialSceneParams params_;
  std::map<std::string, Scene> scenes_;
};

}  // namespace grasplab::trials
