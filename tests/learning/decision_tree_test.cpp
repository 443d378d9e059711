// C4.5 on Quinlan's weather data (known tree), pruning behaviour, JSON
// round trip, cross-validation and merge-classifier selection.
#include "grasplab/learning/decision_tree.hpp"

#include <gtest/gtest.h>

#include <random>

namespace grasplab::learning {
namespace {

// Quinlan (1993) / Weka weather.numeric: outlook, temperature, humidity, windy -> play.
TreeDataset weather() {
  TreeDataset d;
  d.attribute_names = {"outlook", "temperature", "humidity", "windy"};
  d.nominal_values = {{"sunny", "overcast", "rainy"}, {}, {}, {"false", "true"}};
  d.class_names = {"no", "yes"};
  const double S = 0, O = 1, R = 2, F = 0, T = 1;
  struct Row {
    double o, t, h, w;
    int play;
  };
  const Row rows[] = {{S, 85, 85, F, 0}, {S, 80, 90, T, 0}, {O, 83, 86, F, 1}, {R, 70, 96, F, 1},
                      {R, 68, 80, F, 1}, {R, 65, 70, T, 0}, {O, 64, 65, T, 1}, {S, 72, 95, F, 0},
                      {S, 69, 70, F, 1}, {R, 75, 80, F, 1}, {S, 75, 70, T, 1}, {O, 72, 90, T, 1},
                      {O, 81, 75, F, 1}, {R, 71, 91, T, 0}};
  for (const auto& r : rows) {
    d.rows.push_back({r.o, r.t, r.h, r.w});
    d.labels.push_back(r.play);
  }
  return d;
}

const char* kWeatherTree =
    "outlook = sunny\n"
    "|   humidity <= 77.5: yes (2)\n"
    "|   humidity > 77.5: no (3)\n"
    "outlook = overcast: yes (4)\n"
    "outlook = rainy\n"
    "|   windy = false: yes (3)\n"
    "|   windy = true: no (2)\n";

TEST(C45, WeatherDataGivesQuinlansTree) {
  auto t = train_c45(weather(), C45Params{});
  ASSERT_TRUE(t.ok()) << t.error().to_string();
  EXPECT_EQ(t->to_text(), kWeatherTree);
  EXPECT_EQ(t->leaves(), 5);
  // unpruned is the same tree: every leaf is pure
  C45Params unpruned;
  unpruned.prune = false;
  EXPECT_EQ(train_c45(weather(), unpruned)->to_text(), kWeatherTree);
}

TEST(C45, PredictsTrainingCasesOfWeather) {
  const auto d = weather();
  auto t = train_c45(d);
  ASSERT_TRUE(t.ok());
  for (std::size_t i = 0; i < d.rows.size(); ++i)
    EXPECT_EQ(t->predict(d.rows[i]), d.labels[i]) << i;
}

TEST(C45, PessimisticErrorsMatchC45Values) {
  // N = 6, E = 0 at CF 0.25: 6 * (1 - 0.25^(1/6)) = 1.2378 (Quinlan's U_25%(0,6) = 0.206)
  EXPECT_NEAR(pessimistic_extra_errors(6, 0, 0.25), 6 * (1 - std::pow(0.25, 1.0 / 6)), 1e-12);
  EXPECT_NEAR(pessimistic_extra_errors(6, 0, 0.25) / 6, 0.206, 1e-3);
  // U_25%(1, 16) ~= 0.157 (Quinlan 1993, p. 41 example: 16 * 0.157 = 2.512 errors)
  EXPECT_NEAR((1 + pessimistic_extra_errors(16, 1, 0.25)) / 16, 0.157, 0.005);
  EXPECT_GT(pessimistic_extra_errors(16, 1, 0.05), pessimistic_extra_errors(16, 1, 0.25));
}

// 40 cases on one numeric attribute: three cases at x = 0 (2 "no", 1
// "yes"), 37 at x = 1..4 ("yes" but 3 noisy "no"). The unpruned tree splits
// off the cluster (x <= 0.5); Quinlan's estimate keeps that split at
// CF 0.25 (7.13 leaf vs 6.93 subtree errors) and prunes it at CF 0.05
// (10.0 vs 10.06).
TreeDataset noisy_line() {
  TreeDataset d;
  d.attribute_names = {"x"};
  d.nominal_values = {{}};
  d.class_names = {"no", "yes"};
  for (int i = 0; i < 40; ++i) {
    // few distinct values keep C4.5's threshold penalty log2(#cuts)/N small
    d.rows.push_back({i < 3 ? 0.0 : 1.0 + i % 4});
    d.labels.push_back(i == 0 || i == 2 || i == 10 || i == 20 || i == 30 ? 0 : 1);
  }
  return d;
}

TEST(C45, PruningRemovesANoiseSplit) {
  C45Params unpruned;
  unpruned.prune = false;
  auto full = train_c45(noisy_line(), unpruned);
  ASSERT_TRUE(full.ok());
  EXPECT_EQ(full->leaves(), 2) << full->to_text();
  EXPECT_EQ(full->predict({0}), 0);
  EXPECT_NE(full->to_text().find("x <= 0.5"), std::string::npos);
  EXPECT_EQ(train_c45(noisy_line(), C45Params{})->leaves(), 2);
  C45Params strict;
  strict.confidence = 0.05;
  auto pruned = train_c45(noisy_line(), strict);
  ASSERT_TRUE(pruned.ok());
  EXPECT_EQ(pruned->leaves(), 1) << pruned->to_text();
  EXPECT_EQ(pruned->predict({0}), 1);
  // a larger confidence factor prunes less
  C45Params lax;
  lax.confidence = 0.5;
  EXPECT_GE(train_c45(noisy_line(), lax)->leaves(), pruned->leaves());
}

TEST(C45, MinObjectsPerLeafIsRespected) {
  C45Params p;
  p.prune = false;
  p.min_objects = 4;  // the three-case cluster can no longer be a branch
  auto t = train_c45(noisy_line(), p);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->leaves(), 1) << t->to_text();
}

TEST(C45, JsonRoundTripKeepsTheTree) {
  auto t = train_c45(weather());
  ASSERT_TRUE(t.ok());
  auto back = DecisionTree::from_json(t->to_json());
  ASSERT_TRUE(back.ok()) << back.error().to_string();
  EXPECT_EQ(back->to_text(), t->to_text());
  EXPECT_FALSE(DecisionTree::from_json("{not json").ok());
  EXPECT_FALSE(DecisionTree::from_json(R"({"format":"grasplab.c45.v1","attributes":["a"],
    "nominal_values":[[]],"classes":["n","y"],"root":{"weights":[1,2],"class":1,"attribute":5,
    "nominal":false,"threshold":1,"children":[]}})")
                   .ok());
}

TEST(C45, BadInputIsAnError) {
  auto d = weather();
  d.rows[3].pop_back();
  auto t = train_c45(d);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().field, "rows[3]");
  d = weather();
  d.rows[2][2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(train_c45(d).ok());
  d = weather();
  d.labels[0] = 7;
  EXPECT_FALSE(train_c45(d).ok());
  C45Params p;
  p.confidence = 0.9;
  EXPECT_FALSE(train_c45(weather(), p).ok());
  EXPECT_FALSE(train_c45(TreeDataset{}).ok());
}

// Synthetic merge metrics: correct merges have high overlap and low error.
void synthetic_merges(std::vector<MergeMetrics>* m, std::vector<bool>* y, int n,
                      std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < n; ++i) {
    const bool good = u(rng) < 0.5;
    MergeMetrics x;
    x.overlap = good ? 0.5 + 0.5 * u(rng) : 0.6 * u(rng);
    x.distance_error = good ? 0.002 + 0.004 * u(rng) : 0.004 + 0.02 * u(rng);
    x.colour_error = good ? 20 * u(rng) : 10 + 100 * u(rng);
    x.colour_avg_diff = 50 * u(rng);
    x.colour_dev_diff = 30 * u(rng);
    x.size_diff = 300 * u(rng);
    x.spread_diff = 0.05 * u(rng);
    m->push_back(x);
    y->push_back(good);
  }
}

TEST(MergeClassifier, SelectionKeepsFalsePositivesLow) {
  std::vector<MergeMetrics> m;
  std::vector<bool> y;
  synthetic_merges(&m, &y, 300, 5);
  auto c = select_merge_classifier(m, y, 10, 3);
  ASSERT_TRUE(c.ok()) << c.error().to_string();
  EXPECT_EQ(c->candidates.size(), 24u);
  // the chosen candidate has the lowest FPR among those near the best accuracy
  double best_acc = 0;
  for (const auto& k : c->candidates) best_acc = std::max(best_acc, k.cv.accuracy());
  for (const auto& k : c->candidates)
    if (k.cv.accuracy() >= best_acc - 0.03) {
      EXPECT_LE(c->cv.false_positive_rate(), k.cv.false_positive_rate() + 1e-12);
    }
  EXPECT_GT(c->cv.accuracy(), 0.85);
  EXPECT_LT(c->cv.false_positive_rate(), 0.1);
  // held-out data
  std::vector<MergeMetrics> tm;
  std::vector<bool> ty;
  synthetic_merges(&tm, &ty, 200, 99);
  int right = 0;
  for (std::size_t i = 0; i < tm.size(); ++i) right += c->accept(tm[i]) == ty[i] ? 1 : 0;
  EXPECT_GT(right, 170);
  EXPECT_NE(c->report().find("false positive rate"), std::string::npos);
  EXPECT_NE(c->tree.to_text().find("overlap"), std::string::npos);
}

TEST(MergeClassifier, NeedsBothLabels) {
  std::vector<MergeMetrics> m(10);
  std::vector<bool> y(10, true);
  EXPECT_FALSE(select_merge_classifier(m, y).ok());
}

}  // namespace
}  // namespace grasplab::learning
