// Grasp learning (paper §6): outlier filtering, epsilon-greedy training
// (Algorithm 2) against an injected grasp tester, probability split and
// online updates.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/learning/object_model.hpp"

namespace grasplab::learning {

inline constexpr double kPr2GripperOpening = 0.09;  // m, fully open PR2 gripper

// Keeps grasps whose tool-frame origin lies inside the model cloud's
// axis-aligned bounding box (model frame) or outside it by at most
// max_outside (default half the open gripper width, 0.045 m). Returns the
// kept grasps; `removed` (optional) receives the dropped ones.
std::vector<ModelGrasp> filter_outlier_grasps(const ObjectModel& model,
                                              const std::vector<ModelGrasp>& grasps,
                                              double max_outside = kPr2GripperOpening / 2,
                                              std::vector<ModelGrasp>* removed = nullptr);

struct GraspTrialResult {
  bool success = false;
  bool executed = true;  // false when the attempt could not run (unreachable ...)
  std::string note;
};

// One real grasp attempt. The server wires this to the simulator: the
// object at a fresh random pose (from trial_seed), head-camera
// segmentation, recognition, the grasp transformed into the scene,
// reachability, approach, close, lift, success check.
class GraspTester {
 public:
  virtual ~GraspTester() = default;
  virtual GraspTrialResult try_grasp(const ObjectModel& model, const ModelGrasp& grasp,
                                     std::uint64_t trial_seed) = 0;
};

struct TrainingParams {
  double epsilon = 1.0;        // initial exploration rate
  double decay = 0.975;        // epsilon *= decay after every trial
  int attempts_per_grasp = 3;  // N
  std::uint64_t seed = 1;
  int max_trials = 100000;  // safety bound
};

struct TrainingTrial {
  std::size_t grasp = 0;  // index into the input grasp list
  bool explored = false;  // chosen by the random branch
  bool success = false;
  double epsilon = 0;  // epsilon used for this trial's choice
};

struct TrainingReport {
  std::vector<ModelGrasp> grasps;   // trained, zero-success grasps removed, by probability desc
  std::vector<ModelGrasp> removed;  // grasps with zero successes
  std::vector<TrainingTrial> trials;
  double final_epsilon = 0;
  std::size_t high_count = 0;  // probability > 0.5
  std::size_t low_count = 0;   // 0 < probability <= 0.5
};

// Algorithm 2: while untested grasps remain: r ~ U(0, 1); r < epsilon ->
// a random grasp still below N attempts, else the explored grasp of highest
// probability (random one when none is explored yet); test, update, move
// to explored at N attempts; epsilon *= decay. Errors: bad parameters.
Result<TrainingReport> train_grasps(const ObjectModel& model, std::vector<ModelGrasp> grasps,
                                    GraspTester& tester, const TrainingParams& params = {});

// Records one more attempt; with window > 0 the grasp's attempts and
// successes are those of its last `window` attempts (sliding window).
void record_attempt(ModelGrasp& grasp, bool success, int window = 0);

// Indices of grasps with probability > 0.5, and with 0 < probability <= 0.5.
std::vector<std::size_t> high_probability(const std::vector<ModelGrasp>& grasps);
std::vector<std::size_t> low_probability(const std::vector<ModelGrasp>& grasps);

}  // namespace grasplab::learning
