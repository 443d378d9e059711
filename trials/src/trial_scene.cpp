#include "grasplab/trials/trial_scene.hpp"

#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/sim/resting_poses.hpp"

namespace grasplab::trials {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

nlohmann::json pose_json(const Eigen::Isometry3d& t) {
  const Eigen::Quaterniond q(t.linear());
  return {{"p", {t.translation().x(), t.translation().y(), t.translation().z()}},
          {"q", {q.w(), q.x(), q.y(), q.z()}}};
}

}  // namespace

TrialScenes::TrialScenes(std::vector<sim::ObjectSpec> objects, TrialSceneParams params)
    : objects_(std::move(objects)), params_(params) {}

TrialScenes::~TrialScenes() = default;

const sim::ObjectSpec* TrialScenes::spec(const std::string& object) const {
  for (const sim::ObjectSpec& s : objects_)
    if (s.name == object) return &s;
  return nullptr;
}

Result<sim::Environment*> TrialScenes::environment(const std::string& object) {
  auto it = scenes_.find(object);
  if (it != scenes_.end()) return it->second.env.get();
  const sim::ObjectSpec* s = spec(object);
  if (!s) return make_error("not_found", "no object '" + object + "' in the trial set", "object");
  sim::EnvironmentConfig c;
  c.seed = params_.environment_seed;
  c.objects = {*s};
  c.cloud_stride = params_.cloud_stride;
  Result<std::unique_ptr<sim::Environment>> env = sim::Environment::create(c);
  if (!env) return env.error();
  Scene scene;
  scene.env = std::move(env.value());
  scene.rest = to_isometry(scene.env->objects().at(0).pose);
  sim::Environment* raw = scene.env.get();
  scenes_.emplace(object, std::move(scene));
  return raw;
}

Result<PlacedObject> TrialScenes::place(const std::string& object, std::uint64_t seed) {
  if (!(params_.settle_seconds >= 0 && params_.settle_seconds <= 5))
    return make_error("invalid_argument", "settle_seconds must be 0 .. 5", "settle_seconds");
  Result<sim::Environment*> envr = environment(object);
  if (!envr) return envr.error();
  sim::Environment& env = **envr;
  const Scene& scene = scenes_.at(object);
  const auto t0 = std::chrono::steady_clock::now();

  // fresh pose: the settled resting orientation turned about z, moved in the region
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ULL + 17);
  std::uniform_real_distribution<double> ux(params_.x_min, params_.x_max);
  std::uniform_real_distribution<double> uy(params_.y_min, params_.y_max);
  std::uniform_real_distribution<double> yaw(-M_PI, M_PI);
  Eigen::Isometry3d pose = scene.rest;
  pose.linear() = Eigen::AngleAxisd(yaw(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                  scene.rest.linear();
  pose.translation() = Eigen::Vector3d(ux(rng), uy(rng), scene.rest.translation().z() + 0.002);
  // flat objects (a book, a phone) lie on either face, as the lab's scenes
  // place them (sim::Environment), so the views show front and back
  const sim::ObjectExtent e = sim::object_extent(*spec(object));
  const double height = e.max.z - e.min.z;
  const double flat = std::min(e.max.x - e.min.x, e.max.y - e.min.y);
  if (params_.varied_poses) {
    // how it lies, turned about z: its lowest point 2 mm above the table top
    // and the middle of its footprint at the drawn (x, y)
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(Eigen::AngleAxisd(yaw(rng), Eigen::Vector3d::UnitZ())) *
        sim::draw_resting_tilt(*spec(object), rng);
    const sim::ObjectExtent pe = sim::posed_extent(*spec(object), q);
    pose.linear() = q.toRotationMatrix();
    pose.translation() = Eigen::Vector3d(pose.translation().x() - 0.5 * (pe.min.x + pe.max.x),
                                         pose.translation().y() - 0.5 * (pe.min.y + pe.max.y),
                                         env.config().table.top_z + 0.002 - pe.min.z);
  } else if (params_.either_face && height < 0.35 * flat &&
             std::uniform_real_distribution<double>(0, 1)(rng) < 0.5) {
    // a half-turn about the object's x axis through its middle height
    pose.translation() += pose.linear() * Eigen::Vector3d(0, 0, e.min.z + e.max.z);
    pose.rotate(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
    pose.translation() += pose.linear() * Eigen::Vector3d(0, -(e.min.y + e.max.y), 0);
  }
  nlohmann::json state;
  state["version"] = 1;
  state["objects"] = nlohmann::json::array({{{"name", object}, {"pose", pose_json(pose)}}});
  if (Status st = env.restore_state(state.dump()); !st) return st.error();
  env.step(params_.settle_seconds);
  env.take_events();
  PlacedObject out;
  out.object = object;
  const sim::ObjectState s = env.objects().at(0);
  out.object_to_base = to_isometry(s.pose);
  out.place_ms = ms_since(t0);
  if (!s.on_table || s.broken || s.detached)
    return make_error("placement_failed",
                      "object '" + object + "' did not come to rest on the table", "object");

  const auto t1 = std::chrono::steady_clock::now();
  Result<std::vector<sim::ObjectCluster>> clusters = env.segment_objects();
  if (!clusters) return clusters.error();
  out.segment_ms = ms_since(t1);
  const sim::ObjectCluster* best = nullptr;
  for (const sim::ObjectCluster& c : *clusters)
    if (!best || c.segment.cloud.size() > best->segment.cloud.size()) best = &c;
  if (!best || best->segment.cloud.size() < params_.min_cluster_points)
    return make_error("placement_failed",
                      "segmentation found no cluster of " +
                          std::to_string(params_.min_cluster_points) + " points for '" + object +
                          "'",
                      "object");
  out.cloud = best->segment.cloud;
  out.truth_fraction = best->segment.truth_fraction;
  return out;
}

}  // namespace grasplab::trials
