#include "grasplab/sim/resting_poses.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <utility>

#include "grasplab/core/eigen.hpp"
#include "physics_world.hpp"

namespace grasplab::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDropGap = 0.005;      // m between the lowest point and the surface at the start
constexpr double kStillLinear = 0.01;   // m/s: below this (and kStillAngular) the object is still
constexpr double kStillAngular = 0.05;  // rad/s
constexpr double kStillSeconds = 0.5;   // s still before it counts as at rest
constexpr std::size_t kMaxPoints = 20000;  // visual vertices used for heights
constexpr std::size_t kCacheEntries = 256;

using Iso = Eigen::Isometry3d;

// The surface of a drop: a 2 x 2 m table top at z = 0.5 m (the world's
// floor plane at z = 0 is far below).
TableGeometry drop_surface() {
  TableGeometry t;
  t.x_near = -1;
  t.x_far = 1;
  t.y_right = -1;
  t.y_left = 1;
  t.top_z = 0.5;
  t.thickness = 0.04;
  return t;
}

// Visual vertices of every part in the object frame, at most kMaxPoints
// (every k-th vertex of a large mesh).
std::vector<Eigen::Vector3d> object_points(const ObjectSpec& spec) {
  std::size_t total = 0;
  for (const PartSpec& p : spec.parts) total += p.visual.positions.size() / 3;
  const std::size_t stride = std::max<std::size_t>(1, (total + kMaxPoints - 1) / kMaxPoints);
  std::vector<Eigen::Vector3d> out;
  out.reserve(std::min(total, kMaxPoints + spec.parts.size()));
  for (const PartSpec& part : spec.parts) {
    const Iso part_pose = to_isometry(part.pose_in_object);
    const auto& v = part.visual.positions;
    for (std::size_t i = 0; i + 2 < v.size(); i += 3 * stride)
      out.push_back(part_pose * Eigen::Vector3d(v[i], v[i + 1], v[i + 2]));
  }
  return out;
}

double lowest_z(const std::vector<Eigen::Vector3d>& points, const Eigen::Matrix3d& r) {
  double lo = 1e9;
  for (const Eigen::Vector3d& p : points) lo = std::min(lo, (r * p).z());
  return points.empty() ? 0.0 : lo;
}

double height_of(const std::vector<Eigen::Vector3d>& points, const Eigen::Matrix3d& r) {
  double lo = 1e9, hi = -1e9;
  for (const Eigen::Vector3d& p : points) {
    const double z = (r * p).z();
    lo = std::min(lo, z);
    hi = std::max(hi, z);
  }
  return points.empty() ? 0.0 : hi - lo;
}

// The symmetry-equivalent of up-vector u nearest to direction m (both in
// the object frame): the object looks the same lying either way.
Eigen::Vector3d aligned(const Eigen::Vector3d& u, const Eigen::Vector3d& m, SymmetryKind k) {
  switch (k) {
    case SymmetryKind::kNone:
      return u;
    case SymmetryKind::kHalfTurn: {
      const Eigen::Vector3d t(-u.x(), -u.y(), u.z());
      return t.dot(m) > u.dot(m) ? t : u;
    }
    case SymmetryKind::kVertical: {
      // turned about z to m's azimuth
      const double h = std::hypot(u.x(), u.y()), hm = std::hypot(m.x(), m.y());
      if (hm < 1e-9) return Eigen::Vector3d(h, 0, u.z());
      return Eigen::Vector3d(h * m.x() / hm, h * m.y() / hm, u.z());
    }
    case SymmetryKind::kFull:
      return m.normalized();
  }
  return u;
}

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// FNV-1a over the bytes of values.
struct Hasher {
  std::uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= c[i];
      h *= 1099511628211ull;
    }
  }
  void num(double d) { bytes(&d, sizeof d); }
  void num(std::uint64_t v) { bytes(&v, sizeof v); }
  void vec(const Vec3& v) {
    num(v.x);
    num(v.y);
    num(v.z);
  }
  void pose(const Pose& p) {
    vec(p.position);
    num(p.orientation.w);
    num(p.orientation.x);
    num(p.orientation.y);
    num(p.orientation.z);
  }
  void str(const std::string& s) {
    num(static_cast<std::uint64_t>(s.size()));
    bytes(s.data(), s.size());
  }
};

// What a drop test depends on: shapes, masses, joints, friction, the
// visual extent (start heights) and the options.
std::uint64_t content_hash(const ObjectSpec& spec, const DropTestOptions& o) {
  Hasher h;
  h.str(spec.name);
  h.num(static_cast<std::uint64_t>(spec.parts.size()));
  for (const PartSpec& p : spec.parts) {
    h.num(p.mass);
    h.pose(p.pose_in_object);
    h.num(static_cast<std::uint64_t>(p.joint));
    h.num(p.break_force);
    h.vec(p.hinge_axis);
    h.num(static_cast<std::uint64_t>(p.fragile));
    h.num(p.crush_force);
    h.num(static_cast<std::uint64_t>(p.shapes.size()));
    for (const CollisionShape& s : p.shapes) {
      h.num(static_cast<std::uint64_t>(s.kind));
      h.vec(s.half_extents);
      h.num(s.radius);
      h.num(s.height);
      h.num(static_cast<std::uint64_t>(s.hull_points.size()));
      for (const Vec3& q : s.hull_points) h.vec(q);
      h.pose(s.local);
      h.num(s.friction);
    }
    h.num(static_cast<std::uint64_t>(p.visual.positions.size()));
  }
  const ObjectExtent e = object_extent(spec);
  h.vec(e.min);
  h.vec(e.max);
  h.num(static_cast<std::uint64_t>(spec.has_com_override));
  h.vec(spec.com);
  h.num(static_cast<std::uint64_t>(spec.symmetry.kind));
  h.num(static_cast<std::uint64_t>(o.drops));
  h.num(o.settle_seconds);
  h.num(o.cluster_degrees);
  h.num(o.time_step);
  h.num(o.seed);
  return h.h;
}

struct Cache {
  std::mutex mutex;
  std::map<std::pair<std::string, std::uint64_t>, std::shared_ptr<const StablePoseSet>> entries;
  std::deque<std::pair<std::string, std::uint64_t>> order;  // oldest first
  std::atomic<std::uint64_t> computations{0};
};

Cache& cache() {
  static Cache c;
  return c;
}

SettledDrop drop_points(const ObjectSpec& spec, const std::vector<Eigen::Vector3d>& points,
                        const Eigen::Quaterniond& start, double settle_seconds, double time_step) {
  const TableGeometry surface = drop_surface();
  PhysicsConfig pc;
  pc.time_step = time_step;
  PhysicsWorld world(surface, pc);
  // the grippers wait far from the surface
  for (Arm a : {Arm::kLeft, Arm::kRight}) {
    Iso park = Iso::Identity();
    park.translation() = Eigen::Vector3d(0, a == Arm::kLeft ? 4.0 : -4.0, 3.0);
    world.place_gripper(a, park, kGripperMaxOpening);
  }
  const Eigen::Matrix3d r = start.normalized().toRotationMatrix();
  Iso pose = Iso::Identity();
  pose.linear() = r;
  pose.translation() = Eigen::Vector3d(0, 0, surface.top_z + kDropGap - lowest_z(points, r));
  const int index = world.add_object(spec, pose);

  SettledDrop out;
  const int steps =
      static_cast<int>(std::ceil(std::clamp(settle_seconds, 0.1, kMaxSettleSeconds) / time_step));
  double still = 0;
  for (int k = 0; k < steps; ++k) {
    if (!world.step()) break;  // a blow-up: not at rest
    out.seconds += time_step;
    const ObjectObservation& o = world.observation(index);
    if (o.broken || o.detached) break;
    if (o.pose.translation().z() < surface.top_z - 0.05) break;  // off the surface
    const bool is_still = o.touches_table && o.linear_velocity.norm() < kStillLinear &&
                          o.angular_speed < kStillAngular;
    still = is_still ? still + time_step : 0;
    if (still >= kStillSeconds - 1e-9) {
      out.at_rest = true;
      break;
    }
  }
  Iso end = world.observation(index).pose;
  end.translation().z() -= surface.top_z;
  out.pose = end;
  return out;
}

}  // namespace

Eigen::Quaterniond tilt_of(const Eigen::Quaterniond& orientation) {
  const Eigen::Vector3d up = orientation.normalized().conjugate() * Eigen::Vector3d::UnitZ();
  return Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ()).normalized();
}

Eigen::Quaterniond random_orientation(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const double u1 = u(rng), u2 = u(rng), u3 = u(rng);
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  return Eigen::Quaterniond(b * std::cos(2 * kPi * u3), a * std::sin(2 * kPi * u2),
                            a * std::cos(2 * kPi * u2), b * std::sin(2 * kPi * u3))
      .normalized();
}

ObjectExtent posed_extent(const ObjectSpec& spec, const Eigen::Quaterniond& rotation) {
  const Eigen::Matrix3d r = rotation.normalized().toRotationMatrix();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = Eigen::Vector3d::Constant(-1e9);
  for (const PartSpec& part : spec.parts) {
    const Iso part_pose = to_isometry(part.pose_in_object);
    const auto& p = part.visual.positions;
    for (std::size_t i = 0; i + 2 < p.size(); i += 3) {
      const Eigen::Vector3d v = r * (part_pose * Eigen::Vector3d(p[i], p[i + 1], p[i + 2]));
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  }
  if (lo.x() > hi.x()) lo = hi = Eigen::Vector3d::Zero();
  return {from_eigen(lo), from_eigen(hi)};
}

SettledDrop drop_and_settle(const ObjectSpec& spec, const Eigen::Quaterniond& start,
                            double settle_seconds, double time_step) {
  if (spec.parts.empty() || !(time_step > 0 && time_step <= 0.02)) return {};
  return drop_points(spec, object_points(spec), start, settle_seconds, time_step);
}

Result<StablePoseSet> compute_stable_poses(const ObjectSpec& spec, const DropTestOptions& o) {
  if (o.drops < kMinDrops || o.drops > kMaxDrops)
    return make_error(
        "invalid_argument",
        "drops must be " + std::to_string(kMinDrops) + ".." + std::to_string(kMaxDrops), "drops");
  if (!(o.settle_seconds >= 0.5 && o.settle_seconds <= kMaxSettleSeconds))
    return make_error("invalid_argument", "settle_seconds must be 0.5..10 s", "settle_seconds");
  if (!(o.cluster_degrees >= 1 && o.cluster_degrees <= 45))
    return make_error("invalid_argument", "cluster_degrees must be 1..45", "cluster_degrees");
  if (!(o.time_step > 0 && o.time_step <= 0.02))
    return make_error("invalid_argument", "time_step must be in (0, 0.02] s", "time_step");
  bool has_shape = false;
  for (const PartSpec& p : spec.parts) has_shape = has_shape || !p.shapes.empty();
  if (!has_shape)
    return make_error("invalid_argument",
                      "object '" + spec.name + "' has no parts with collision shapes", "parts");

  const std::vector<Eigen::Vector3d> points = object_points(spec);
  std::mt19937_64 rng(o.seed);
  const double tolerance = o.cluster_degrees * kPi / 180;
  struct Cluster {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();                        // of aligned up-vectors
    std::vector<std::pair<Eigen::Vector3d, Eigen::Quaterniond>> members;  // up, orientation
  };
  std::vector<Cluster> clusters;
  StablePoseSet out;
  for (int d = 0; d < o.drops; ++d) {
    const Eigen::Quaterniond start = random_orientation(rng);
    const SettledDrop drop = drop_points(spec, points, start, o.settle_seconds, o.time_step);
    ++out.drops;
    if (!drop.at_rest) continue;
    ++out.settled;
    const Eigen::Quaterniond q(drop.pose.linear());
    const Eigen::Vector3d up = (q.conjugate() * Eigen::Vector3d::UnitZ()).normalized();
    // the nearest cluster within the tolerance, else a new one
    int best = -1;
    double best_angle = tolerance;
    for (std::size_t c = 0; c < clusters.size(); ++c) {
      const Eigen::Vector3d mean = clusters[c].sum.normalized();
      const double a = angle_between(aligned(up, mean, spec.symmetry.kind), mean);
      if (a <= best_angle) {
        best_angle = a;
        best = static_cast<int>(c);
      }
    }
    if (best < 0) {
      clusters.emplace_back();
      best = static_cast<int>(clusters.size()) - 1;
      clusters[best].sum = up;
    } else {
      clusters[best].sum += aligned(up, clusters[best].sum.normalized(), spec.symmetry.kind);
    }
    clusters[best].members.emplace_back(up, q);
  }
  if (out.settled == 0)
    return make_error("failed_precondition",
                      "none of the " + std::to_string(out.drops) + " drops of '" + spec.name +
                          "' came to rest within " + std::to_string(o.settle_seconds) + " s",
                      "resting");
  for (const Cluster& c : clusters) {
    const Eigen::Vector3d mean = c.sum.normalized();
    // the member nearest the mean stands for the pose
    std::size_t rep = 0;
    double rep_angle = 1e9;
    for (std::size_t m = 0; m < c.members.size(); ++m) {
      const double a = angle_between(aligned(c.members[m].first, mean, spec.symmetry.kind), mean);
      if (a < rep_angle - 1e-12) {
        rep_angle = a;
        rep = m;
      }
    }
    StablePose p;
    p.up_in_object = c.members[rep].first;
    p.tilt = tilt_of(c.members[rep].second);
    p.count = static_cast<int>(c.members.size());
    p.probability = double(p.count) / out.settled;
    p.height = height_of(points, p.tilt.toRotationMatrix());
    out.poses.push_back(p);
  }
  std::stable_sort(out.poses.begin(), out.poses.end(),
                   [](const StablePose& a, const StablePose& b) { return a.count > b.count; });
  return out;
}

Result<std::shared_ptr<const StablePoseSet>> stable_poses(const ObjectSpec& spec,
                                                          const DropTestOptions& options) {
  Cache& c = cache();
  const std::pair<std::string, std::uint64_t> key{spec.name, content_hash(spec, options)};
  {
    std::lock_guard<std::mutex> lock(c.mutex);
    auto it = c.entries.find(key);
    if (it != c.entries.end()) return it->second;
  }
  // computed outside the lock: two threads asking at once both compute
  // the same (deterministic) result, and the first stored is kept
  Result<StablePoseSet> r = compute_stable_poses(spec, options);
  if (!r) return r.error();
  ++c.computations;
  auto value = std::make_shared<const StablePoseSet>(std::move(r.value()));
  std::lock_guard<std::mutex> lock(c.mutex);
  auto [it, inserted] = c.entries.emplace(key, value);
  std::shared_ptr<const StablePoseSet> kept = it->second;
  if (inserted) {
    c.order.push_back(key);
    while (c.order.size() > kCacheEntries) {
      c.entries.erase(c.order.front());
      c.order.pop_front();
    }
  }
  return kept;
}

std::size_t stable_pose_cache_size() {
  std::lock_guard<std::mutex> lock(cache().mutex);
  return cache().entries.size();
}

std::uint64_t stable_pose_computations() {
  return cache().computations.load();
}

Eigen::Quaterniond draw_resting_tilt(const ObjectSpec& spec, std::mt19937_64& rng, bool most_stable,
                                     const DropTestOptions& options) {
  constexpr double kFreeSettleSeconds = 4.0;  // s a "free" object's drop may take to come to rest
  if (spec.resting == RestingMode::kUpright) return Eigen::Quaterniond::Identity();
  // the drop tests run only when a stable pose is wanted (not for a free drop)
  const auto poses = [&]() -> std::shared_ptr<const StablePoseSet> {
    Result<std::shared_ptr<const StablePoseSet>> set = stable_poses(spec, options);
    return set && !(*set)->poses.empty() ? *set : nullptr;
  };
  const auto most_frequent = [&] {
    const auto set = poses();
    return set ? set->poses.front().tilt : Eigen::Quaterniond::Identity();
  };
  if (most_stable) return most_frequent();
  if (spec.resting == RestingMode::kFaces) {
    const auto set = poses();
    if (!set) return Eigen::Quaterniond::Identity();
    const double u = std::uniform_real_distribution<double>(0, 1)(rng);
    double sum = 0;
    for (const StablePose& p : set->poses) {
      sum += p.probability;
      if (u < sum) return p.tilt;
    }
    return set->poses.back().tilt;
  }
  for (int attempt = 0; attempt < 3; ++attempt) {
    const SettledDrop d =
        drop_and_settle(spec, random_orientation(rng), kFreeSettleSeconds, options.time_step);
    if (d.at_rest) return tilt_of(Eigen::Quaterniond(d.pose.linear()));
  }
  return most_frequent();
}

}  // namespace grasplab::sim
