// Outlier filter, epsilon-greedy training, online updates.
#include "grasplab/learning/grasp_learning.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace grasplab::learning {

std::vector<ModelGrasp> filter_outlier_grasps(const ObjectModel& model,
                                              const std::vector<ModelGrasp>& grasps,
                                              double max_outside,
                                              std::vector<ModelGrasp>* removed) {
  Eigen::AlignedBox3d box;
  for (const auto& p : model.cloud.points) box.extend(Eigen::Vector3d(p.x, p.y, p.z));
  std::vector<ModelGrasp> kept;
  for (const auto& g : grasps) {
    const Eigen::Vector3d p = g.pose_in_model.translation();
    // distance from the box (0 inside)
    const double d = box.isEmpty() ? std::numeric_limits<double>::infinity()
                                   : ((box.min() - p).cwiseMax(p - box.max()).cwiseMax(0.0)).norm();
    if (d <= max_outside && p.allFinite())
      kept.push_back(g);
    else if (removed)
      removed->push_back(g);
  }
  return kept;
}

void record_attempt(ModelGrasp& g, bool success, int window) {
  if (window <= 0) {
    ++g.attempts;
    if (success) ++g.successes;
    return;
  }
  g.history.push_back(success ? 1 : 0);
  if (g.history.size() > static_cast<std::size_t>(window))
    g.history.erase(g.history.begin(), g.history.end() - window);
  g.attempts = static_cast<int>(g.history.size());
  g.successes = static_cast<int>(std::count(g.history.begin(), g.history.end(), 1));
}

std::vector<std::size_t> high_probability(const std::vector<ModelGrasp>& grasps) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < grasps.size(); ++i)
    if (grasps[i].probability() > 0.5) out.push_back(i);
  return out;
}
std::vector<std::size_t> low_probability(const std::vector<ModelGrasp>& grasps) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < grasps.size(); ++i) {
    const double p = grasps[i].probability();
    if (p > 0 && p <= 0.5) out.push_back(i);
  }
  return out;
}

Result<TrainingReport> train_grasps(const ObjectModel& model, std::vector<ModelGrasp> grasps,
                                    GraspTester& tester, const TrainingParams& params) {
  if (!(params.epsilon >= 0 && params.epsilon <= 1))
    return make_error("invalid_argument", "epsilon must be in [0, 1]", "epsilon");
  if (!(params.decay > 0 && params.decay <= 1))
    return make_error("invalid_argument", "decay must be in (0, 1]", "decay");
  if (params.attempts_per_grasp < 1 || params.attempts_per_grasp > 1000)
    return make_error("invalid_argument", "attempts_per_grasp must be in [1, 1000]",
                      "attempts_per_grasp");
  if (params.max_trials < 1)
    return make_error("invalid_argument", "max_trials must be >= 1", "max_trials");
  TrainingReport rep;
  std::mt19937_64 rng(params.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<std::size_t> untested(grasps.size()), explored;
  for (std::size_t i = 0; i < grasps.size(); ++i) untested[i] = i;
  double eps = params.epsilon;
  int trial = 0;
  while (!untested.empty() && trial < params.max_trials) {
    const double r = u01(rng);
    std::size_t g = 0;
    bool explore = r < eps || explored.empty();
    std::size_t slot = 0;
    if (explore) {
      std::uniform_int_distribution<std::size_t> pick(0, untested.size() - 1);
      slot = pick(rng);
      g = untested[slot];
    } else {
      g = *std::max_element(explored.begin(), explored.end(), [&](std::size_t a, std::size_t b) {
        return grasps[a].probability() < grasps[b].probability();
      });
    }
    const std::uint64_t trial_seed = params.seed * 1000003ULL + static_cast<std::uint64_t>(trial);
    const GraspTrialResult res = tester.try_grasp(model, grasps[g], trial_seed);
    // an attempt that could not run still counts: the grasp was unusable
    const bool success = res.executed && res.success;
    record_attempt(grasps[g], success);
    rep.trials.push_back({g, explore, success, eps});
    if (explore && grasps[g].attempts >= params.attempts_per_grasp) {
      explored.push_back(g);
      untested.erase(untested.begin() + static_cast<std::ptrdiff_t>(slot));
    }
    eps *= params.decay;
    ++trial;
  }
  rep.final_epsilon = eps;
  for (auto& g : grasps) (g.successes > 0 ? rep.grasps : rep.removed).push_back(std::move(g));
  std::stable_sort(
      rep.grasps.begin(), rep.grasps.end(),
      [](const ModelGrasp& a, const ModelGrasp& b) { return a.probability() > b.probability(); });
  rep.high_count = high_probability(rep.grasps).size();
  rep.low_count = low_probability(rep.grasps).size();
  return rep;
}

}  // namespace grasplab::learning
