// How an object comes to lie on a table: drop tests in the lab's Bullet
// world (sim/src/physics_world.hpp) with the object alone on a flat, level
// surface. Used by scenes with varied poses (EnvironmentConfig::varied_poses)
// and by `grasplab sim objects`.
//
// Frames: a "surface frame" has z up (the surface normal) and its origin on
// the surface; a pose "up to yaw" is a rotation of the object frame into it
// whose turn about z is left open. Units: metres, seconds, radians.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "grasplab/core/result.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/sim/object_spec.hpp"

namespace grasplab::sim {

// Limits of a drop test run.
inline constexpr int kMinDrops = 8;
inline constexpr int kMaxDrops = 64;
inline constexpr double kMaxSettleSeconds = 10.0;

struct DropTestOptions {
  int drops = 48;                // random starting orientations, kMinDrops..kMaxDrops
  double settle_seconds = 4.0;   // s of simulated time a drop may take to come to rest, 0.5..10
  double cluster_degrees = 10;   // up-vectors within this angle are one pose, 1..45
  double time_step = 1.0 / 240;  // s, physics step (the scene's default)
  std::uint64_t seed = 1;        // the starting orientations
};

// One way the object lies, up to yaw.
struct StablePose {
  // The surface's up (+z) in the object frame (unit): which way up it lies.
  // Under the object's declared symmetry equivalent up-vectors are one pose.
  Eigen::Vector3d up_in_object = Eigen::Vector3d::UnitZ();
  // A rotation of the object frame into the surface frame in which it lies
  // so (tilt * up_in_object = +z); any yaw about z may follow it. Taken
  // from the settled drop nearest the cluster's mean.
  Eigen::Quaterniond tilt = Eigen::Quaterniond::Identity();
  double probability = 0;  // share of the settled drops that ended so, 0..1
  int count = 0;           // settled drops that ended so
  double height = 0;       // m: the object's height above the surface lying so
};

struct StablePoseSet {
  std::vector<StablePose> poses;  // most frequent first; probabilities sum to 1
  int drops = 0;                  // drops run
  int settled = 0;                // drops that came to rest (the others are not counted)
};

// Drops the object `drops` times from random orientations (its lowest point
// 5 mm above the surface, at rest), lets each settle for at most
// settle_seconds, and clusters the final up-vectors (greedy, in drop order,
// against each cluster's mean, folded by the object's symmetry). A drop that
// did not come to rest in time, left the surface, or broke or detached a
// part is dropped. Deterministic for given spec and options.
// Errors: "invalid_argument" (an option out of range, field named; an
// object without parts or shapes, field "parts"), "failed_precondition"
// (no drop came to rest).
Result<StablePoseSet> compute_stable_poses(const ObjectSpec& spec,
                                           const DropTestOptions& options = {});

// compute_stable_poses, computed once per object and options and kept in a
// process-wide cache (thread-safe; keyed by the object's name and a hash of
// its geometry, masses and friction, so a changed object is computed anew;
// at most 256 entries, the oldest forgotten first). Errors as above (not cached).
Result<std::shared_ptr<const StablePoseSet>> stable_poses(const ObjectSpec& spec,
                                                          const DropTestOptions& options = {});

// Entries in stable_poses' cache, and how many computations it ran (tests).
std::size_t stable_pose_cache_size();
std::uint64_t stable_pose_computations();

struct SettledDrop {
  bool at_rest = false;  // came to rest within the bound, on the surface, nothing broken
  // object frame in the surface frame where it came to rest (the drop
  // starts above the origin)
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  double seconds = 0;  // s of simulated time run
};

// One drop: the object alone, starting at rest with orientation `start`
// (object frame in the surface frame) and its lowest point 5 mm above the
// surface, simulated until it was still (< 1 cm/s, < 0.05 rad/s) for 0.5 s
// or for settle_seconds (clamped to 0.1..kMaxSettleSeconds).
SettledDrop drop_and_settle(const ObjectSpec& spec, const Eigen::Quaterniond& start,
                            double settle_seconds, double time_step = 1.0 / 240);

// The rotation that takes the object frame of `orientation` (object in a
// z-up frame) into that frame with its turn about z removed: the tilt of a
// resting pose, so that orientation = Rz(some yaw) * tilt_of(orientation).
Eigen::Quaterniond tilt_of(const Eigen::Quaterniond& orientation);

// Extent of the object's visual mesh turned by `rotation` (object frame
// into some frame F): min/max corners in F, metres.
ObjectExtent posed_extent(const ObjectSpec& spec, const Eigen::Quaterniond& rotation);

// A rotation drawn uniformly over all rotations (Shoemake's method).
Eigen::Quaterniond random_orientation(std::mt19937_64& rng);

// How `spec` lies in a scene with varied poses, drawn from `rng` by its
// `resting` rule: "upright" the identity; "faces" one of its stable poses
// (stable_poses, with `options`) by frequency; "free" the tilt a drop from a
// random orientation settled in (drop_and_settle, up to 3 drops of at most
// 4 s, then the most stable pose). `most_stable`: the most frequent stable
// pose for "faces" and "free" without drawing (an object placed again after
// it left the table). Returns the tilt: object frame into a z-up frame, any
// yaw about z may follow. An object whose drop tests fail stands upright.
Eigen::Quaterniond draw_resting_tilt(const ObjectSpec& spec, std::mt19937_64& rng,
                                     bool most_stable = false, const DropTestOptions& options = {});

}  // namespace grasplab::sim
