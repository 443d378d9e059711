#include "grasplab/trials/sim_grasp_tester.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/sim/pr2_kinematics.hpp"

namespace grasplab::trials {
namespace {

using Clock = std::chrono::steady_clock;
constexpr const char* kUnreachable = "grasp not reachable by either arm";

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::string model_key(const learning::ObjectModel& m) {
  return std::to_string(m.id) + "|" + m.label + "|" + std::to_string(m.cloud.size());
}

}  // namespace

Eigen::Isometry3d flipped_about_approach(const Eigen::Isometry3d& grasp) {
  Eigen::Isometry3d g = grasp;
  g.linear() =
      grasp.linear() * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return g;
}

SimGraspTester::SimGraspTester(std::vector<sim::ObjectSpec> objects, SimTesterParams params)
    : params_(params), scenes_(std::move(objects), params.scene) {}

SimGraspTester::~SimGraspTester() = default;

void SimGraspTester::set_object_for_label(const std::string& label, const std::string& object) {
  label_to_object_[label] = object;
}

Result<std::string> SimGraspTester::object_for(const learning::ObjectModel& model) const {
  auto it = label_to_object_.find(model.label);
  if (it != label_to_object_.end()) return it->second;
  for (const sim::ObjectSpec& s : scenes_.objects())
    if (s.label == model.label || s.name == model.label) return s.name;
  return make_error("not_found", "no simulated object for model label '" + model.label + "'",
                    "label");
}

const learning::Recognizer* SimGraspTester::recognizer_for(const learning::ObjectModel& model,
                                                           Status& error) {
  const std::string key = model_key(model);
  auto it = recognizers_.find(key);
  if (it != recognizers_.end()) return it->second.get();
  if (recognizers_.size() >= 64) recognizers_.clear();  // bounded cache
  auto r = std::make_unique<learning::Recognizer>(params_.recognition);
  if (Status st = r->add_model(model); !st) {
    error = st;
    return nullptr;
  }
  return recognizers_.emplace(key, std::move(r)).first->second.get();
}

void SimGraspTester::execute(sim::Environment& env, const Eigen::Isometry3d& grasp,
                             TrialRecord& rec) {
  const auto t0 = Clock::now();
  // the nearer arm first, each with the grasp as given and turned about x
  const sim::Arm near_arm = grasp.translation().y() >= 0 ? sim::Arm::kLeft : sim::Arm::kRight;
  const sim::Arm far_arm = near_arm == sim::Arm::kLeft ? sim::Arm::kRight : sim::Arm::kLeft;
  bool found = false;
  sim::GraspPlan plan;
  plan.approach_distance = params_.approach_distance;
  plan.lift_height = params_.lift_height;
  plan.hold_seconds = params_.hold_seconds;
  for (sim::Arm arm : {near_arm, far_arm}) {
    for (const Eigen::Isometry3d& g : {grasp, flipped_about_approach(grasp)}) {
      Eigen::Isometry3d pre = g;
      pre.translation() -= g.linear().col(0) * params_.approach_distance;
      const sim::IkResult a =
          sim::solve_ik(env.kinematics(), arm, g, sim::Pr2Kinematics::ready_pose(arm));
      if (!a.reachable) continue;
      const sim::IkResult b = sim::solve_ik(env.kinematics(), arm, pre, a.joints);
      if (!b.reachable) continue;
      plan.arm = arm;
      plan.grasp = g;
      rec.arm = arm;
      found = true;
      break;
    }
    if (found) break;
  }
  rec.grasp_in_scene = found ? plan.grasp : grasp;
  if (!found) {
    rec.note = kUnreachable;
    rec.execute_ms = ms_since(t0);
    return;
  }
  const sim::GraspTrial t = sim::execute_grasp(env, plan);
  rec.reachable = t.reachable;
  rec.success = t.succeeded;
  if (!t.succeeded) rec.note = t.detail;
  rec.execute_ms = ms_since(t0);
}

void SimGraspTester::account(const TrialRecord& rec) {
  ++stats_.trials;
  stats_.placed += rec.placed;
  stats_.recognised += rec.recognised;
  stats_.reachable += rec.reachable;
  stats_.succeeded += rec.success;
  stats_.total_ms += rec.total_ms;
  stats_.place_ms += rec.place_ms;
  stats_.segment_ms += rec.segment_ms;
  stats_.recognise_ms += rec.recognise_ms;
  stats_.execute_ms += rec.execute_ms;
}

TrialRecord SimGraspTester::run_model_trial(const learning::ObjectModel& model,
                                            const learning::ModelGrasp& grasp,
                                            std::uint64_t trial_seed) {
  return run_ranked_trial(model, {grasp}, trial_seed);
}

TrialRecord SimGraspTester::run_ranked_trial(const learning::ObjectModel& model,
                                             const std::vector<learning::ModelGrasp>& ranked,
                                             std::uint64_t trial_seed) {
  const auto t0 = Clock::now();
  TrialRecord rec;
  rec.seed = trial_seed;
  Result<std::string> object = object_for(model);
  if (!object) {
    rec.note = object.error().message;
    rec.total_ms = ms_since(t0);
    account(rec);
    return rec;
  }
  rec.object = *object;
  Result<PlacedObject> placed = scenes_.place(*object, trial_seed);
  if (!placed) {
    rec.note = placed.error().to_string();
    rec.total_ms = ms_since(t0);
    account(rec);
    return rec;
  }
  rec.placed = true;
  rec.place_ms = placed->place_ms;
  rec.segment_ms = placed->segment_ms;

  // recognise the segmented cloud against the model: its pose in the scene
  const auto t1 = Clock::now();
  Status error = ok_status();
  const learning::Recognizer* recognizer = recognizer_for(model, error);
  Eigen::Isometry3d model_to_scene = Eigen::Isometry3d::Identity();
  if (!recognizer) {
    rec.note = "model preparation failed: " + error.error().to_string();
  } else {
    Result<learning::Recognition> r = recognizer->recognise(placed->cloud);
    if (!r) {
      rec.note = "recognition failed: " + r.error().to_string();
    } else if (!r->known) {
      rec.note = "not recognised (error " + std::to_string(r->error) + ")";
    } else {
      rec.recognised = true;
      model_to_scene = r->model_to_scene;
    }
  }
  rec.recognise_ms = ms_since(t1);
  if (rec.recognised && ranked.empty()) rec.note = "no grasp to try";
  if (rec.recognised && !ranked.empty()) {
    Result<sim::Environment*> env = scenes_.environment(*object);
    // the first grasp an arm reaches is executed (IK only for the others)
    const std::size_t n = std::min<std::size_t>(ranked.size(), 20);
    for (std::size_t i = 0; env && i < n; ++i) {
      TrialRecord attempt = rec;
      execute(**env, model_to_scene * ranked[i].pose_in_model, attempt);
      if (attempt.note != kUnreachable || i + 1 == n) {
        rec = attempt;
        break;
      }
    }
  }
  rec.total_ms = ms_since(t0);
  account(rec);
  return rec;
}

learning::GraspTrialResult SimGraspTester::try_grasp(const learning::ObjectModel& model,
                                                     const learning::ModelGrasp& grasp,
                                                     std::uint64_t trial_seed) {
  const TrialRecord rec = run_model_trial(model, grasp, trial_seed);
  learning::GraspTrialResult out;
  out.success = rec.success;
  out.executed = rec.placed && rec.recognised && rec.reachable;
  out.note = rec.note;
  return out;
}

TrialRecord SimGraspTester::run_planned_trial(const std::string& object,
                                              const ScenePlanner& planner,
                                              std::uint64_t trial_seed) {
  const auto t0 = Clock::now();
  TrialRecord rec;
  rec.object = object;
  rec.seed = trial_seed;
  Result<PlacedObject> placed = scenes_.place(object, trial_seed);
  if (!placed) {
    rec.note = placed.error().to_string();
  } else {
    rec.placed = true;
    rec.recognised = true;  // nothing to recognise: the planner sees the scene
    rec.place_ms = placed->place_ms;
    rec.segment_ms = placed->segment_ms;
    const auto t1 = Clock::now();
    Result<sim::Environment*> env = scenes_.environment(object);
    std::vector<Eigen::Isometry3d> candidates;
    if (env) candidates = planner(*placed, **env);
    rec.recognise_ms = ms_since(t1);
    // the first candidate an arm reaches is executed
    const std::size_t n = std::min<std::size_t>(candidates.size(), 20);
    for (std::size_t i = 0; env && i < n; ++i) {
      TrialRecord attempt = rec;
      execute(**env, candidates[i], attempt);
      if (attempt.note != kUnreachable || i + 1 == n) {
        rec = attempt;
        break;
      }
    }
    if (candidates.empty()) rec.note = "the planner found no grasp";
  }
  rec.total_ms = ms_since(t0);
  account(rec);
  return rec;
}

TrialRecord SimGraspTester::run_object_trial(const std::string& object,
                                             const Eigen::Isometry3d& grasp_in_object,
                                             std::uint64_t trial_seed) {
  const auto t0 = Clock::now();
  TrialRecord rec;
  rec.object = object;
  rec.seed = trial_seed;
  Result<PlacedObject> placed = scenes_.place(object, trial_seed);
  if (!placed) {
    rec.note = placed.error().to_string();
  } else {
    rec.placed = rec.recognised = true;
    rec.place_ms = placed->place_ms;
    rec.segment_ms = placed->segment_ms;
    Result<sim::Environment*> env = scenes_.environment(object);
    if (env) execute(**env, placed->object_to_base * grasp_in_object, rec);
  }
  rec.total_ms = ms_since(t0);
  account(rec);
  return rec;
}

}  // namespace grasplab::trials
