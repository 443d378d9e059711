#include "grasplab/trials/demonstration_generator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::trials {
namespace {

using Iso = Eigen::Isometry3d;
using V3 = Eigen::Vector3d;

constexpr double kDeg = M_PI / 180.0;
// Pose error a recognised model adds to a grasp, as the expert's calibration
// tries it: metres along the table, radians about the vertical.
constexpr double kExpertCalibrationShift = 0.01;
constexpr double kExpertCalibrationYaw = 5 * kDeg;

Iso rotate_about_world_z(const Iso& g, double angle) {
  Iso out = g;
  out.linear() = Eigen::AngleAxisd(angle, V3::UnitZ()).toRotationMatrix() * g.linear();
  return out;
}

bool has_delicate_part(const sim::ObjectSpec& s) {
  for (std::size_t i = 1; i < s.parts.size(); ++i)
    if (s.parts[i].fragile || s.parts[i].joint == sim::PartJoint::kDetachable) return true;
  return !s.parts.empty() && s.parts[0].fragile;
}

// Horizontal side grasp at the given height fraction of `extent_spec`'s
// height: approach from the nearer shoulder, closing horizontally.
Iso side_grasp(const sim::ObjectSpec& extent_spec, const PlacedObject& placed, double height_frac,
               double yaw_noise) {
  const sim::ObjectExtent e = sim::object_extent(extent_spec);
  const V3 c_obj(0.5 * (e.min.x + e.max.x), 0.5 * (e.min.y + e.max.y),
                 e.min.z + height_frac * (e.max.z - e.min.z));
  const V3 c = placed.object_to_base * c_obj;
  const V3 shoulder(0.0, c.y() >= 0 ? 0.19 : -0.19, 0.0);
  V3 x = c - shoulder;
  x.z() = 0;
  if (x.norm() < 1e-6) x = V3::UnitX();
  x.normalize();
  x = Eigen::AngleAxisd(yaw_noise, V3::UnitZ()) * x;
  const V3 y = V3::UnitZ().cross(x).normalized();
  Iso g = Iso::Identity();
  g.linear().col(0) = x;
  g.linear().col(1) = y;
  g.linear().col(2) = x.cross(y);
  g.translation() = c;
  return g;
}

double half_length(const sim::ObjectSpec& s) {
  const sim::ObjectExtent e = sim::object_extent(s);
  return 0.5 * std::max(e.max.x - e.min.x, e.max.y - e.min.y);
}

// Offset of the centre of mass along the object's long horizontal axis,
// from the extent centre (what top_down_grasp_for's offset measures).
double com_offset(const sim::ObjectSpec& s) {
  if (!s.has_com_override) return 0.0;
  const sim::ObjectExtent e = sim::object_extent(s);
  const bool long_x = (e.max.x - e.min.x) >= (e.max.y - e.min.y);
  const double off =
      long_x ? s.com.x - 0.5 * (e.min.x + e.max.x) : s.com.y - 0.5 * (e.min.y + e.max.y);
  // just on the centre side of the balance point (a heavy head is often too
  // wide to straddle)
  return off > 0 ? std::max(0.0, off - 0.025) : std::min(0.0, off + 0.025);
}

Iso top_down(const sim::ObjectSpec& spec, const PlacedObject& placed, sim::Environment& env,
             double offset) {
  Result<sim::GraspPlan> plan = sim::top_down_grasp_for(env, spec.name, offset);
  if (plan) return plan->grasp;
  return side_grasp(spec, placed, 0.5, 0.0);
}

// Top-down on the rim of a bowl, basket or box at the end of its long axis,
// closing radially (along that axis) so one finger goes inside the wall and
// one outside: kRimInset in from the outer edge. A symmetric object's
// recognised yaw is arbitrary; this grasp stays a rim grasp under any yaw.
constexpr double kRimInset = 0.01;  // metres

Iso rim_grasp(const sim::ObjectSpec& spec, const PlacedObject& placed, sim::Environment& env) {
  Iso g = top_down(spec, placed, env, half_length(spec) - kRimInset);
  return rotate_about_world_z(g, M_PI / 2);
}

Result<std::int64_t> ensure_user(storage::Store& store, const std::string& name, std::int64_t now) {
  if (auto u = store.users().find_by_username(name)) return u->id;
  storage::NewUser u;
  u.username = name;
  u.created_at_ms = now;
  auto created = store.users().create(u);
  if (!created) return created.error();
  return created->id;
}

}  // namespace

std::string to_string(DemoProfile p) {
  return p == DemoProfile::kCrowd ? "crowd" : "expert";
}

Result<DemoProfile> profile_from_string(const std::string& s) {
  if (s == "crowd") return DemoProfile::kCrowd;
  if (s == "expert") return DemoProfile::kExpert;
  return make_error("invalid_argument", "profile must be crowd or expert", "profile");
}

Iso profile_grasp(DemoProfile profile, const sim::ObjectSpec& spec, const PlacedObject& placed,
                  sim::Environment& env, std::uint64_t seed, int expert_strategy) {
  std::mt19937_64 rng(seed * 0xD1B54A32D192ED03ULL + 5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  if (profile == DemoProfile::kExpert) {
    sim::ObjectSpec root = spec;
    root.parts.resize(1);
    const double hl = half_length(spec);
    Iso g;
    switch (std::clamp(expert_strategy, 0, kExpertStrategies - 1)) {
      case 0:
        g = top_down(spec, placed, env, com_offset(spec));
        break;
      case 1:
        g = side_grasp(root, placed, 0.5, 0.0);
        break;
      case 2:
        g = side_grasp(root, placed, 0.3, 0.0);
        break;
      case 3:
        g = top_down(spec, placed, env, 0.3 * hl);
        break;
      case 4:
        g = top_down(spec, placed, env, -0.3 * hl);
        break;
      case 5:
        g = side_grasp(root, placed, 0.75, 0.0);
        break;
      default:  // 6: the rim, fingers either side of the wall
        g = rim_grasp(spec, placed, env);
        break;
    }
    g = rotate_about_world_z(g, 3 * kDeg * u(rng));
    g.translation() += V3(0.003 * u(rng), 0.003 * u(rng), 0.0);
    return g;
  }
  // crowd
  const double r = 0.5 * (u(rng) + 1.0);
  const double hl = half_length(spec);
  Iso g;
  if (r < 0.15) {  // poor: far along the object, badly turned
    g = top_down(spec, placed, env, 0.85 * hl * u(rng));
    g = rotate_about_world_z(g, 60 * kDeg * u(rng));
  } else if (r < 0.40) {  // from the side at some height
    g = side_grasp(spec, placed, 0.5 + 0.3 * u(rng), 15 * kDeg * u(rng));
  } else {  // roughly from above
    g = top_down(spec, placed, env, 0.35 * hl * u(rng));
    g = rotate_about_world_z(g, 20 * kDeg * u(rng));
    g.translation().z() += 0.0125 * u(rng) - 0.0025;
    const V3 closing = g.linear().col(1);
    g.linear() = Eigen::AngleAxisd(10 * kDeg * u(rng), closing).toRotationMatrix() * g.linear();
  }
  g.translation() += V3(0.006 * u(rng), 0.006 * u(rng), 0.0);
  return g;
}

const char* expert_strategy_name(int strategy) {
  static constexpr const char* kNames[kExpertStrategies] = {
      "top-down centre", "side 50 %", "side 30 %",   "top-down +30 %",
      "top-down -30 %",  "side 75 %", "top-down rim"};
  return kNames[std::clamp(strategy, 0, kExpertStrategies - 1)];
}

ExpertCalibration calibrate_expert(SimGraspTester& tester, const sim::ObjectSpec& spec,
                                   std::uint64_t seed, int poses) {
  ExpertCalibration cal;
  cal.tries = 2 * poses;
  // objects with delicate parts: the expert knows to hold the sturdy part
  std::vector<int> order = {0, 3, 4, 1, 2, 5, 6};
  if (has_delicate_part(spec)) order = {1, 2, 5, 0, 3, 4, 6};
  // Each calibration pose is tried twice: the grasp as planned, and the same
  // grasp displaced as a recognised pose would displace it
  // (kExpertCalibrationShift along a drawn horizontal direction, turned by up
  // to kExpertCalibrationYaw). A kind that holds only when placed exactly (a
  // top-down grasp in the middle of a bowl) scores below one that tolerates
  // the error, which is what the learned grasps meet at fresh poses.
  int perfect = 0;
  for (int s : order) {
    int ok = 0;
    for (int k = 0; k < poses; ++k) {
      const std::uint64_t trial_seed = seed * 977 + 424242 + static_cast<std::uint64_t>(k);
      std::mt19937_64 rng(trial_seed * 31 + static_cast<std::uint64_t>(s));
      std::uniform_real_distribution<double> u(-1.0, 1.0);
      const double dir = M_PI * u(rng), yaw = kExpertCalibrationYaw * u(rng);
      for (bool displaced : {false, true}) {
        auto planner = [&](const PlacedObject& placed, sim::Environment& env) {
          Iso g = profile_grasp(DemoProfile::kExpert, spec, placed, env, trial_seed, s);
          if (displaced) {
            g = rotate_about_world_z(g, yaw);
            g.translation() += kExpertCalibrationShift * V3(std::cos(dir), std::sin(dir), 0.0);
          }
          return std::vector<Iso>{g};
        };
        ok += tester.run_planned_trial(spec.name, planner, trial_seed).success;
      }
    }
    cal.ranked.push_back({s, ok});
    if (ok == cal.tries && ++perfect == 2) break;  // two kinds cannot be beaten
  }
  // best first; ties keep the expert's order
  std::stable_sort(cal.ranked.begin(), cal.ranked.end(),
                   [](const auto& x, const auto& y) { return x.second > y.second; });
  return cal;
}

int choose_expert_strategy(SimGraspTester& tester, const sim::ObjectSpec& spec, std::uint64_t seed,
                           int poses) {
  return calibrate_expert(tester, spec, seed, poses).ranked.front().first;
}

Result<GenerateReport> generate_demonstrations(storage::Store& store, const GenerateParams& p,
                                               const Progress& progress) {
  if (p.objects.empty() || p.objects.size() > 64)
    return make_error("invalid_argument", "1 .. 64 objects needed", "objects");
  if (p.views_per_object < 1 || p.views_per_object > 500)
    return make_error("invalid_argument", "views per object must be 1 .. 500", "views");
  if (!(p.mislabel_rate >= 0 && p.mislabel_rate <= 0.5))
    return make_error("invalid_argument", "mislabel rate must be 0 .. 0.5", "mislabel_rate");
  if (p.max_attempts_per_view < 1 || p.max_attempts_per_view > 50)
    return make_error("invalid_argument", "attempts per view must be 1 .. 50",
                      "max_attempts_per_view");
  if (p.expert_calibration_poses < 1 || p.expert_calibration_poses > 10)
    return make_error("invalid_argument", "expert calibration poses must be 1 .. 10",
                      "expert_calibration_poses");
  if (p.min_per_object < 0 || p.min_per_object > 500)
    return make_error("invalid_argument", "minimum per object must be 0 .. 500", "min_per_object");
  if (p.extra_attempts_per_object < 0 || p.extra_attempts_per_object > 500)
    return make_error("invalid_argument", "extra attempts per object must be 0 .. 500",
                      "extra_attempts_per_object");
  if (p.jpeg_quality < 1 || p.jpeg_quality > 100)
    return make_error("invalid_argument", "JPEG quality must be 1 .. 100", "jpeg_quality");
  const auto t0 = std::chrono::steady_clock::now();
  GenerateReport rep;
  const std::string profile = to_string(p.profile);
  const std::string study_name =
      p.study_name.empty()
          ? "simulated " + profile + " (" + std::to_string(p.objects.size()) + " objects)"
          : p.study_name;

  // the rows a demonstration refers to: a scripted participant, a study
  // with one condition named after the profile, an environment, a session
  Result<std::int64_t> user = ensure_user(store, "sim_" + profile, p.now_ms);
  if (!user) return user.error();
  auto studies = store.studies().list_studies();
  if (!studies) return studies.error();
  for (const storage::Study& s : *studies)
    if (s.name == study_name) rep.study_id = s.id;
  if (rep.study_id == 0) {
    storage::NewStudy ns;
    ns.name = study_name;
    ns.description =
        "Simulated " + profile + " demonstrations generated by grasplab learn generate";
    ns.created_at_ms = p.now_ms;
    auto created = store.studies().create_study(ns);
    if (!created) return created.error();
    rep.study_id = created->id;
  }
  auto conditions = store.studies().list_conditions(rep.study_id);
  if (!conditions) return conditions.error();
  for (const storage::Condition& c : *conditions)
    if (c.name == profile) rep.condition_id = c.id;
  if (rep.condition_id == 0) {
    auto created = store.studies().create_condition(
        {rep.study_id, profile, storage::FeedbackLevel::none, "default"});
    if (!created) return created.error();
    rep.condition_id = created->id;
  }
  const std::string env_name = "simulated " + profile + " trials";
  std::int64_t env_id = 0;
  auto envs = store.environments().list();
  if (!envs) return envs.error();
  for (const storage::Environment& e : *envs)
    if (e.name == env_name) env_id = e.id;
  if (env_id == 0) {
    auto created = store.environments().create(
        {env_name, "trials", static_cast<std::int64_t>(p.scene.environment_seed), p.now_ms});
    if (!created) return created.error();
    env_id = created->id;
  }
  storage::NewParticipantSession ns;
  ns.user_id = *user;
  ns.study_id = rep.study_id;
  ns.condition_id = rep.condition_id;
  ns.environment_id = env_id;
  ns.started_at_ms = p.now_ms;
  auto session = store.sessions().start(ns);
  if (!session) return session.error();
  rep.session_id = session->id;

  SimTesterParams tp;
  tp.scene = p.scene;
  SimGraspTester tester(p.objects, tp);
  std::mt19937_64 label_rng(p.seed * 7919 + 3);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const int total = static_cast<int>(p.objects.size()) * p.views_per_object;
  int done = 0;
  for (std::size_t oi = 0; oi < p.objects.size(); ++oi) {
    const sim::ObjectSpec& spec = p.objects[oi];
    // the expert's two best kinds by calibration, alternated over the views
    // when the second lifted on at least half the calibration tries (a
    // researcher demonstrates more than one way to hold an object; Algorithm
    // 2 then keeps whichever works from the recognised pose); else the best
    int strategy = 0, second = -1;
    if (p.profile == DemoProfile::kExpert) {
      const ExpertCalibration cal =
          calibrate_expert(tester, spec, p.seed + oi, p.expert_calibration_poses);
      strategy = cal.ranked[0].first;
      if (cal.ranked.size() > 1 && 2 * cal.ranked[1].second >= cal.tries)
        second = cal.ranked[1].first;
    }
    rep.expert_strategy[spec.name] = strategy;
    if (second >= 0) rep.expert_second_strategy[spec.name] = second;
    rep.per_object[spec.name] = 0;
    const int wanted_min = std::min(p.min_per_object, p.views_per_object);
    int extra_left = p.extra_attempts_per_object;
    // views past views_per_object exist only for fair coverage (bounded by
    // extra_left); their trial seeds continue the sequence, so the wanted
    // views draw the same poses and grasps as without it
    for (int v = 0;; ++v) {
      const bool extra = v >= p.views_per_object;
      if (extra && (rep.per_object[spec.name] >= wanted_min || extra_left <= 0)) break;
      // an expert whose grasp kind has not lifted the object in any view
      // tries the next kind (a 3-pose calibration can pick a kind that fails
      // everywhere when every kind failed on those poses: seen on the dragon)
      if (extra && p.profile == DemoProfile::kExpert && rep.per_object[spec.name] == 0) {
        strategy = (strategy + 1) % kExpertStrategies;
        second = -1;
      }
      for (int a = 0; a < p.max_attempts_per_view; ++a) {
        if (extra && extra_left-- <= 0) break;
        const std::uint64_t trial_seed =
            ((p.seed * 1009 + oi) * 1013 + static_cast<std::uint64_t>(v)) * 64 +
            static_cast<std::uint64_t>(a);
        PlacedObject seen;
        std::vector<std::uint8_t> jpeg;
        auto planner = [&](const PlacedObject& placed, sim::Environment& env) {
          seen = placed;
          if (p.head_image) {
            auto img = env.render_jpeg(sim::CameraId::kHead, p.jpeg_quality);
            if (img) jpeg = std::move(img.value());
          }
          const int kind = second >= 0 && v % 2 == 1 ? second : strategy;
          return std::vector<Iso>{profile_grasp(p.profile, spec, placed, env, trial_seed, kind)};
        };
        const TrialRecord rec = tester.run_planned_trial(spec.name, planner, trial_seed);
        ++rep.attempts;
        ++rep.attempts_per_object[spec.name];
        rep.extra_attempts += extra;
        if (!rec.success) {
          if (rec.reachable) ++rep.failed_pickups;
          continue;
        }
        Result<sim::Environment*> env = tester.scenes().environment(spec.name);
        if (!env) return env.error();
        const sim::GripperReading grip = (*env)->gripper(rec.arm);
        storage::NewDemonstration d;
        d.session_id = rep.session_id;
        d.time_ms = p.now_ms + rep.attempts;
        std::string label = spec.label;
        if (p.profile == DemoProfile::kCrowd && p.objects.size() > 1 &&
            u01(label_rng) < p.mislabel_rate) {
          std::size_t other = static_cast<std::size_t>(u01(label_rng) * (p.objects.size() - 1));
          if (other >= oi) ++other;
          label = p.objects[std::min(other, p.objects.size() - 1)].label;
          ++rep.mislabelled;
        }
        d.label = label;
        d.arm = rec.arm == sim::Arm::kLeft ? storage::Arm::left : storage::Arm::right;
        d.gripper_pose = to_pose(rec.grasp_in_scene);
        for (int f = 0; f < 2; ++f) {
          storage::PressureArray& pa = f == 0 ? d.left_finger : d.right_finger;
          pa.rows = sim::GripperReading::kRows;
          pa.cols = sim::GripperReading::kColumns;
          pa.values.assign(grip.pads[f].begin(), grip.pads[f].end());
        }
        d.cloud = seen.cloud;
        d.head_image_jpeg = std::move(jpeg);
        d.ground_truth =
            storage::GroundTruth{spec.name + "_1", spec.name, to_pose(seen.object_to_base)};
        auto id = store.demonstrations().add(d);
        if (!id) return id.error();
        ++rep.demonstrations;
        ++rep.per_object[spec.name];
        break;
      }
      if (extra) continue;
      ++done;
      if (progress) progress(done, total);
    }
  }
  (void)store.sessions().end(rep.session_id, p.now_ms + rep.attempts,
                             storage::SessionStatus::completed, std::nullopt);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace grasplab::trials
