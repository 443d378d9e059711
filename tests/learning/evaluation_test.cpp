// Evaluation on a small seeded synthetic set: sub-sampling, holdout with
// swap, ground-truth labelled merge pairs -> C4.5, the Markdown/SVG report.
#include "grasplab/learning/evaluation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

#include "grasplab/learning/synthetic.hpp"

namespace grasplab::learning {
namespace {

std::vector<TruthView> dataset(int per_object, std::uint64_t seed) {
  std::vector<TruthView> out;
  ViewParams vp;
  vp.spacing = 0.006;
  std::mt19937_64 rng(seed);
  std::int64_t id = 1;
  for (const auto& o : default_objects()) {
    if (o.name != "cereal_box" && o.name != "ball" && o.name != "bracket" && o.name != "bottle")
      continue;
    for (int k = 0; k < per_object; ++k) {
      Eigen::Isometry3d p = random_table_pose(o, vp, rng);
      p.linear() =
          Eigen::AngleAxisd(6.283 * k / per_object, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      TruthView tv;
      tv.view.id = id++;
      tv.view.label = o.name;
      tv.view.cloud = render_view(o, p, vp, rng).cloud;
      tv.object_to_base = p;
      tv.object = o.name;
      tv.symmetry = o.symmetry;
      out.push_back(std::move(tv));
    }
  }
  return out;
}

std::vector<View> plain(const std::vector<TruthView>& t) {
  std::vector<View> v;
  for (const auto& x : t) v.push_back(x.view);
  return v;
}

TEST(Evaluation, SubsamplingAndHoldoutRecogniseTheObjects) {
  const auto views = plain(dataset(8, 3));
  RecognitionEvalParams p;
  p.iterations = 2;
  auto s = evaluate_recognition_subsampling(views, threshold_decision(), p);
  ASSERT_TRUE(s.ok()) << s.error().to_string();
  ASSERT_EQ(s->accuracies.size(), 2u);
  std::string cm;
  for (std::size_t r = 0; r < s->confusion.labels.size(); ++r) {
    cm += s->confusion.labels[r] + ":";
    for (int c : s->confusion.counts[r]) cm += " " + std::to_string(c);
    cm += "\n";
  }
  EXPECT_GT(s->mean, 0.8) << cm;
  EXPECT_EQ(s->confusion.total(), 2 * 16);  // half of 32 views tested per iteration
  EXPECT_EQ(s->confusion.labels.size(), 4u);
  auto h = evaluate_holdout_swap(views, threshold_decision(), p);
  ASSERT_TRUE(h.ok());
  EXPECT_EQ(h->confusion.total(), 32);
  EXPECT_NEAR(h->mean, 0.5 * (h->accuracy_ab + h->accuracy_ba), 1e-12);
  EXPECT_GT(h->mean, 0.8);
}

TEST(Evaluation, GroundTruthPairsTrainAMergeTreeAndAReportIsWritten) {
  const auto views = dataset(6, 9);
  auto pairs = label_pairs_from_truth(views, BuildParams{}, 0, 1);
  ASSERT_TRUE(pairs.ok());
  EXPECT_EQ(pairs->size(), 4u * 15u);  // all same-label pairs
  std::vector<MergeMetrics> m;
  std::vector<bool> y;
  int pos = 0;
  for (const auto& p : *pairs) {
    m.push_back(p.metrics);
    y.push_back(p.correct);
    pos += p.correct ? 1 : 0;
  }
  ASSERT_GT(pos, 3);
  ASSERT_LT(pos, static_cast<int>(pairs->size()) - 3);
  auto c = select_merge_classifier(m, y, 5, 1);
  ASSERT_TRUE(c.ok()) << c.error().to_string();
  // a tree that always answers the majority class scores this much: the
  // trained one must do better, and accept few wrong merges
  const int n = static_cast<int>(pairs->size());
  const double majority = static_cast<double>(std::max(pos, n - pos)) / n;
  EXPECT_GT(c->cv.accuracy(), majority + 0.02) << pos << " of " << n << " pairs correct";
  EXPECT_LE(c->cv.false_positive_rate(), 0.1);

  SubsamplingResult s;
  s.accuracies = {0.9, 0.8};
  s.mean = 0.85;
  s.sd = 0.07;
  s.confusion.labels = {"a", "b"};
  s.confusion.counts = {{3, 1, 0}, {0, 4, 1}};
  ReportData d;
  d.classifier = &*c;
  d.subsampling = &s;
  d.grasp_success = {{"ball", {{"crowd", 0.8}, {"geometric", 0.6}}}};
  const auto dir = std::filesystem::path(::testing::TempDir()) / "grasplab_learning_report";
  auto md = write_report(d, dir.string());
  ASSERT_TRUE(md.ok()) << md.error().to_string();
  EXPECT_NE(md->find("false positive rate"), std::string::npos);
  EXPECT_NE(md->find("85.0 % ± 7.0 %"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "report.md"));
  std::ifstream svg(dir / "confusion_subsampling.svg");
  std::string text((std::istreambuf_iterator<char>(svg)), {});
  EXPECT_NE(text.find("<svg"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "grasp_success.svg"));
  std::filesystem::remove_all(dir);
}

TEST(Evaluation, ReportBarSectionsWriteChartAndTable) {
  ReportData d;
  d.grasp_success_text = "Fig. 14 paragraph";
  d.grasp_success = {{"cup", {{"crowd", 0.9}}}};
  d.bar_sections.push_back({"High-probability grasps (Fig. 15)",
                            "share above 0.5",
                            "high_probability.svg",
                            {{"cup", {{"crowd", 0.5}, {"expert", 0.75}}}}});
  const auto dir = std::filesystem::path(::testing::TempDir()) / "grasplab_learning_bars";
  auto md = write_report(d, dir.string());
  ASSERT_TRUE(md.ok()) << md.error().to_string();
  EXPECT_NE(md->find("Fig. 14 paragraph"), std::string::npos);
  EXPECT_NE(md->find("## High-probability grasps (Fig. 15)"), std::string::npos);
  EXPECT_NE(md->find("| cup | 50.0 % | 75.0 % |"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "high_probability.svg"));
  // a section file name must not leave the report directory
  d.bar_sections[0].file = "../escape.svg";
  auto bad = write_report(d, dir.string());
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "file");
  std::filesystem::remove_all(dir);
}

TEST(Evaluation, BadInput) {
  std::vector<View> one(1);
  one[0].label = "x";
  EXPECT_FALSE(evaluate_recognition_subsampling(one, threshold_decision(), {}).ok());
  RecognitionEvalParams p;
  p.iterations = 0;
  EXPECT_FALSE(evaluate_recognition_subsampling({}, threshold_decision(), p).ok());
  ReportData d;
  auto r = write_report(d, "/proc/forbidden/report");
  EXPECT_FALSE(r.ok());
}

}  // namespace
}  // namespace grasplab::learning
