// Evaluations of the paper's §7 on labelled views, and a Markdown report
// writer with SVG plots. The `grasplab learn evaluate` CLI (server/) calls
// these.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/learning/decision_tree.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/recognition.hpp"

namespace grasplab::learning {

// Rows: actual label; columns: predicted label (labels + "unknown").
struct ConfusionMatrix {
  std::vector<std::string> labels;  // sorted; the last column is "unknown"
  std::vector<std::vector<int>> counts;
  void add(const std::string& actual, const std::string& predicted);
  int total() const;
  double accuracy() const;
};

struct RecognitionEvalParams {
  int iterations = 5;
  double train_fraction = 0.5;  // per object, rest is the test set
  std::uint64_t seed = 1;
  BuildParams build;
  RecognitionParams recognition;
};

struct SubsamplingResult {
  std::vector<double> accuracies;  // per iteration, [0, 1]
  double mean = 0, sd = 0;         // sample standard deviation
  ConfusionMatrix confusion;       // summed over iterations
};

// Repeated random sub-sampling validation (paper §7.2.1): per iteration
// each label's views are split at random into train/test, models are built
// per label, test views recognised. Errors: fewer than 2 views of a label,
// bad parameters.
Result<SubsamplingResult> evaluate_recognition_subsampling(const std::vector<View>& views,
                                                           const MergeDecision& decide,
                                                           const RecognitionEvalParams& params);

struct HoldoutResult {
  double accuracy_ab = 0, accuracy_ba = 0, mean = 0;
  ConfusionMatrix confusion;
};
// Holdout with swap (§7.2.2): halves A and B; train A test B, then swap.
Result<HoldoutResult> evaluate_holdout_swap(const std::vector<View>& views,
                                            const MergeDecision& decide,
                                            const RecognitionEvalParams& params);

// A view with its ground-truth object pose (simulation).
struct TruthView {
  View view;
  Eigen::Isometry3d object_to_base = Eigen::Isometry3d::Identity();
  std::string object;       // the simulated object's name (not the possibly wrong label)
  ObjectSymmetry symmetry;  // of that object (trials fills it from the object's spec)
};
struct LabelledPair {
  std::int64_t base_view = 0, target_view = 0;
  MergeMetrics metrics;
  bool correct = false;
};
// Registers pairs of same-label views (all pairs, or a seeded sample of at
// most max_pairs) and labels them from ground truth (merge_matches_truth).
Result<std::vector<LabelledPair>> label_pairs_from_truth(const std::vector<TruthView>& views,
                                                         const BuildParams& params,
                                                         std::size_t max_pairs, std::uint64_t seed,
                                                         const TruthTolerance& tol = {});

// Grasp success rates per object for the grasp sources compared in Fig. 14.
struct GraspSuccessRow {
  std::string object;
  std::map<std::string, double> success;  // source ("crowd", "expert", "geometric") -> [0, 1]
};

// A further bar-chart section of the report (Fig. 15, Fig. 17 ...): a
// Markdown paragraph, the chart (written to `file`, an .svg name) and a
// table of the same values.
struct ReportBars {
  std::string title;
  std::string text;
  std::string file;
  std::vector<GraspSuccessRow> rows;
};

struct ReportData {
  std::string title = "grasplab learning evaluation";
  const MergeClassifier* classifier = nullptr;
  const SubsamplingResult* subsampling = nullptr;
  const HoldoutResult* holdout = nullptr;
  std::vector<GraspSuccessRow> grasp_success;
  std::string grasp_success_text;  // paragraph above the Fig. 14 chart
  std::vector<ReportBars> bar_sections;
  std::vector<std::pair<std::string, std::string>> notes;  // key, value lines
  // Markdown sections (heading, body) written right after the notes, before
  // every other section: the fresh-scene and strict pose figures come first
  std::vector<std::pair<std::string, std::string>> lead_sections;
};

// SVG heat map of a confusion matrix (row-normalised).
std::string confusion_svg(const ConfusionMatrix& m);
// SVG grouped bar chart, values in [0, 1].
std::string bars_svg(const std::vector<GraspSuccessRow>& rows);

// Writes <dir>/report.md plus SVG files next to it; returns the Markdown.
// Errors: "io_error" when the directory cannot be written.
Result<std::string> write_report(const ReportData& data, const std::string& dir);

}  // namespace grasplab::learning
