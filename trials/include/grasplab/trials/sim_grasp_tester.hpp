// The simulator-backed GraspTester of the learning core (paper Algorithm 2,
// §6): every trial is a real attempt in the simulated lab.
//
// One trial: the model's object alone on the table at a fresh random
// resting pose (from the trial seed), head-camera segmentation
// (Environment::segment_objects), recognition of the segmented cloud
// against the model (learning::Recognizer: the model's pose in the scene),
// the model grasp moved into the scene, reachability by IK for either arm
// (and the gripper turned 180 degrees about its approach axis, which a
// parallel gripper does not tell apart), then sim::execute_grasp: approach,
// close, lift 15 cm, hold 1 s. Success = the pickup_succeeded event (object
// held by both fingers >= 5 cm above the table) and still held at the end.
//
// A trial that cannot run (placement failed, not recognised, unreachable)
// reports executed = false with the reason; Algorithm 2 counts it as a
// failed attempt. Deterministic per seed. Not thread-safe: one tester per
// thread.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "grasplab/learning/grasp_learning.hpp"
#include "grasplab/learning/recognition.hpp"
#include "grasplab/trials/trial_scene.hpp"

namespace grasplab::trials {

struct SimTesterParams {
  TrialSceneParams scene;
  learning::RecognitionParams recognition;
  double approach_distance = 0.10;  // m, pre-grasp back-off along the tool's -x
  double lift_height = 0.15;        // m
  double hold_seconds = 1.0;        // s held at the top before judging
};

// What happened in one trial (wall-clock milliseconds per stage).
struct TrialRecord {
  std::string object;
  std::uint64_t seed = 0;
  bool placed = false, recognised = false, reachable = false, success = false;
  sim::Arm arm = sim::Arm::kRight;  // the arm that executed the grasp
  std::string note;                 // why it failed, in words
  Eigen::Isometry3d grasp_in_scene = Eigen::Isometry3d::Identity();  // base_link
  double place_ms = 0, segment_ms = 0, recognise_ms = 0, execute_ms = 0, total_ms = 0;
};

struct TesterStats {
  int trials = 0, placed = 0, recognised = 0, reachable = 0, succeeded = 0;
  double total_ms = 0, place_ms = 0, segment_ms = 0, recognise_ms = 0, execute_ms = 0;
  double mean_ms() const { return trials > 0 ? total_ms / trials : 0.0; }
};

class SimGraspTester : public learning::GraspTester {
 public:
  explicit SimGraspTester(std::vector<sim::ObjectSpec> objects, SimTesterParams params = {});
  ~SimGraspTester() override;

  // The simulated object a model label stands for. By default a model is
  // tried on the object whose label (or name) equals the model's label.
  void set_object_for_label(const std::string& label, const std::string& object);
  // Errors: not_found when no object matches.
  Result<std::string> object_for(const learning::ObjectModel& model) const;

  learning::GraspTrialResult try_grasp(const learning::ObjectModel& model,
                                       const learning::ModelGrasp& grasp,
                                       std::uint64_t trial_seed) override;
  // The same trial with everything it recorded.
  TrialRecord run_model_trial(const learning::ObjectModel& model, const learning::ModelGrasp& grasp,
                              std::uint64_t trial_seed);
  // A trial the way a robot uses its database: one placement, one
  // segmentation and recognition, then the first of `ranked` (best first,
  // model frame) that an arm reaches is executed. At most 20 are checked.
  TrialRecord run_ranked_trial(const learning::ObjectModel& model,
                               const std::vector<learning::ModelGrasp>& ranked,
                               std::uint64_t trial_seed);

  // Candidate grasps (tool frame in base_link, best first) for the placed
  // object; the first reachable one is executed. A planner that stands for
  // a robot sees only `placed.cloud` (the geometric baseline); scripted
  // demonstrators may read the truth (placed.object_to_base, the env).
  using ScenePlanner = std::function<std::vector<Eigen::Isometry3d>(const PlacedObject& placed,
                                                                    sim::Environment& env)>;
  // A trial whose grasp a planner chooses in the scene.
  TrialRecord run_planned_trial(const std::string& object, const ScenePlanner& planner,
                                std::uint64_t trial_seed);
  // A trial of a grasp given in the object's own frame (ground truth), for
  // tests and scripted checks.
  TrialRecord run_object_trial(const std::string& object, const Eigen::Isometry3d& grasp_in_object,
                               std::uint64_t trial_seed);

  const TesterStats& stats() const { return stats_; }
  void reset_stats() { stats_ = {}; }
  TrialScenes& scenes() { return scenes_; }
  const SimTesterParams& params() const { return params_; }

 private:
  const learning::Recognizer* recognizer_for(const learning::ObjectModel& model, Status& error);
  // Executes a scene grasp (base_link) on the placed object: IK check for
  // both arms and the flipped grasp, then sim::execute_grasp.
  void execute(sim::Environment& env, const Eigen::Isometry3d& grasp, TrialRecord& rec);
  void account(const TrialRecord& rec);

  SimTesterParams params_;
  TrialScenes scenes_;
  std::map<std::string, std::string> label_to_object_;
  std::map<std::string, std::unique_ptr<learning::Recognizer>> recognizers_;  // by model key
  TesterStats stats_;
};

// Moves the tool frame for the simulator: x = approach, y = closing, the
// same convention as learning's grasps; turned 180 degrees about x.
Eigen::Isometry3d flipped_about_approach(const Eigen::Isometry3d& grasp);

}  // namespace grasplab::trials
