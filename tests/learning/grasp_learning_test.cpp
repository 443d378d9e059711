// Outlier filter and epsilon-greedy training arithmetic. The tester here is
// a deterministic test double for the selection arithmetic only; the real
// tester is the simulator, wired by server/.
#include "grasplab/learning/grasp_learning.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

namespace grasplab::learning {
namespace {

ObjectModel cube_model() {
  ObjectModel m;
  m.id = 1;
  m.label = "cube";
  for (int i = 0; i <= 10; ++i)
    for (int j = 0; j <= 10; ++j)
      for (float z : {0.0f, 0.1f}) m.cloud.points.push_back({0.01f * i, 0.01f * j, z, 9, 9, 9});
  return m;
}

ModelGrasp at(double x, double y, double z, std::int64_t id) {
  ModelGrasp g;
  g.pose_in_model.translation() = Eigen::Vector3d(x, y, z);
  g.source_view = id;
  return g;
}

TEST(OutlierFilter, RemovesExactlyTheFarGrasps) {
  const auto m = cube_model();  // box [0, 0.1]^3
  std::vector<ModelGrasp> g = {
      at(0.05, 0.05, 0.05, 1),    // inside
      at(0.14, 0.05, 0.05, 2),    // 0.04 outside: kept
      at(0.15, 0.05, 0.05, 3),    // 0.05 outside: removed
      at(0.13, 0.13, 0.05, 4),    // corner, 0.03*sqrt(2) = 0.0424: kept
      at(0.14, 0.14, 0.05, 5),    // corner, 0.04*sqrt(2) = 0.0566: removed
      at(0.05, 0.05, -0.044, 6),  // below, 0.044: kept
      at(0.05, 0.05, 0.2, 7),     // above, 0.1: removed
  };
  std::vector<ModelGrasp> removed;
  const auto kept = filter_outlier_grasps(m, g, 0.045, &removed);
  std::vector<std::int64_t> k, r;
  for (const auto& x : kept) k.push_back(x.source_view);
  for (const auto& x : removed) r.push_back(x.source_view);
  EXPECT_EQ(k, (std::vector<std::int64_t>{1, 2, 4, 6}));
  EXPECT_EQ(r, (std::vector<std::int64_t>{3, 5, 7}));
  // a wider gripper keeps more
  EXPECT_EQ(filter_outlier_grasps(m, g, 0.06).size(), 6u);
}

// Deterministic double: grasp with source_view v succeeds on attempt k when
// pattern[v][k % size] is true.
class PatternTester : public GraspTester {
 public:
  std::map<std::int64_t, std::vector<bool>> pattern;
  std::map<std::int64_t, int> calls;
  GraspTrialResult try_grasp(const ObjectModel&, const ModelGrasp& g, std::uint64_t) override {
    const auto& p = pattern.at(g.source_view);
    const int k = calls[g.source_view]++;
    return {p[static_cast<std::size_t>(k) % p.size()], true, ""};
  }
};

std::vector<ModelGrasp> five_grasps(PatternTester* t) {
  std::vector<ModelGrasp> g;
  for (int i = 0; i < 5; ++i) g.push_back(at(0.05, 0.05, 0.05, i));
  t->pattern[0] = {true};                // always succeeds
  t->pattern[1] = {false};               // never: removed after training
  t->pattern[2] = {true, false, false};  // 1/3
  t->pattern[3] = {true, true, false};   // 2/3
  t->pattern[4] = {false};               // never
  return g;
}

TEST(EpsilonGreedy, EpsilonDecaysByTheFactorEveryTrial) {
  PatternTester t;
  auto g = five_grasps(&t);
  auto rep = train_grasps(cube_model(), g, t, TrainingParams{});
  ASSERT_TRUE(rep.ok());
  for (std::size_t k = 0; k < rep->trials.size(); ++k)
    EXPECT_NEAR(rep->trials[k].epsilon, std::pow(0.975, static_cast<double>(k)), 1e-12);
  EXPECT_NEAR(rep->final_epsilon, std::pow(0.975, static_cast<double>(rep->trials.size())), 1e-12);
}

TEST(EpsilonGreedy, EveryGraspGetsAtLeastNAttemptsAndFailuresAreDropped) {
  PatternTester t;
  auto g = five_grasps(&t);
  TrainingParams p;
  p.seed = 9;
  auto rep = train_grasps(cube_model(), g, t, p);
  ASSERT_TRUE(rep.ok());
  std::map<std::int64_t, int> attempts;
  for (const auto& x : rep->grasps) attempts[x.source_view] = x.attempts;
  for (const auto& x : rep->removed) attempts[x.source_view] = x.attempts;
  ASSERT_EQ(attempts.size(), 5u);
  for (const auto& [id, n] : attempts) EXPECT_GE(n, 3) << id;
  std::vector<std::int64_t> removed;
  for (const auto& x : rep->removed) removed.push_back(x.source_view);
  std::sort(removed.begin(), removed.end());
  EXPECT_EQ(removed, (std::vector<std::int64_t>{1, 4}));
  // sorted by probability; high (> 0.5) and low (<= 0.5) split
  ASSERT_EQ(rep->grasps.size(), 3u);
  EXPECT_EQ(rep->grasps.front().source_view, 0);
  EXPECT_EQ(rep->high_count + rep->low_count, 3u);
  for (std::size_t i = 0; i + 1 < rep->grasps.size(); ++i)
    EXPECT_GE(rep->grasps[i].probability(), rep->grasps[i + 1].probability());
  // tester calls equal recorded attempts
  int calls = 0;
  for (const auto& [id, c] : t.calls) calls += c;
  EXPECT_EQ(calls, static_cast<int>(rep->trials.size()));
}

TEST(EpsilonGreedy, ExploitationPicksTheBestExploredGrasp) {
  PatternTester t;
  auto g = five_grasps(&t);
  TrainingParams p;
  p.epsilon = 0.3;  // exploit often
  p.seed = 4;
  auto rep = train_grasps(cube_model(), g, t, p);
  ASSERT_TRUE(rep.ok());
  // replay: track probabilities and check each exploiting choice was argmax
  std::map<std::size_t, std::pair<int, int>> stats;  // attempts, successes
  std::vector<std::size_t> explored;
  int exploits = 0;
  for (const auto& tr : rep->trials) {
    if (!tr.explored) {
      ++exploits;
      double best = -1;
      for (auto e : explored) {
        const auto& [a, s] = stats[e];
        best = std::max(best, a ? static_cast<double>(s) / a : 0.0);
      }
      const auto& [a, s] = stats[tr.grasp];
      EXPECT_DOUBLE_EQ(a ? static_cast<double>(s) / a : 0.0, best);
    }
    auto& st = stats[tr.grasp];
    ++st.first;
    st.second += tr.success ? 1 : 0;
    if (tr.explored && st.first == 3) explored.push_back(tr.grasp);
  }
  EXPECT_GT(exploits, 0);
}

TEST(EpsilonGreedy, BadParameters) {
  PatternTester t;
  auto g = five_grasps(&t);
  TrainingParams p;
  p.decay = 1.5;
  EXPECT_FALSE(train_grasps(cube_model(), g, t, p).ok());
  p = {};
  p.attempts_per_grasp = 0;
  EXPECT_FALSE(train_grasps(cube_model(), g, t, p).ok());
  // no grasps: nothing to do, not an error
  auto rep = train_grasps(cube_model(), {}, t, TrainingParams{});
  ASSERT_TRUE(rep.ok());
  EXPECT_TRUE(rep->trials.empty());
}

TEST(OnlineUpdates, SlidingWindowForgetsOldAttempts) {
  ModelGrasp g;
  for (int i = 0; i < 10; ++i) record_attempt(g, false, 4);
  EXPECT_EQ(g.attempts, 4);
  EXPECT_DOUBLE_EQ(g.probability(), 0.0);
  for (int i = 0; i < 3; ++i) record_attempt(g, true, 4);
  EXPECT_DOUBLE_EQ(g.probability(), 0.75);
  ModelGrasp h;
  record_attempt(h, true);
  record_attempt(h, false);
  record_attempt(h, true);
  EXPECT_EQ(h.attempts, 3);
  EXPECT_EQ(h.successes, 2);
  EXPECT_EQ(high_probability({h}).size(), 1u);
  EXPECT_EQ(low_probability({g, h}).size(), 0u);
}

}  // namespace
}  // namespace grasplab::learning
