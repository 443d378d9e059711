// C4.5 decision trees (Quinlan 1993), written for the merge classifier:
// gain ratio with the "gain at least average" rule, numeric attributes
// split at midpoints between sorted distinct values (with the release-8
// MDL penalty log2(#thresholds)/N on a numeric gain), nominal attributes
// split one branch per value, weighted cases (used as class costs), a
// minimum weight of cases per branch, and error-based (pessimistic) pruning
// with confidence factor CF (0.25 as Quinlan). No missing values, no
// subtree raising. Trees print as text and round-trip through JSON.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/learning/metrics.hpp"

namespace grasplab::learning {

struct TreeDataset {
  std::vector<std::string> attribute_names;
  // per attribute: empty = numeric; otherwise the nominal values, and rows
  // hold the value's index (0, 1, ...) as a double
  std::vector<std::vector<std::string>> nominal_values;
  std::vector<std::string> class_names;  // labels index into this
  std::vector<std::vector<double>> rows;
  std::vector<int> labels;
  std::vector<double> weights;  // empty = all 1
};

struct C45Params {
  double confidence = 0.25;  // pruning confidence factor, (0, 0.5]
  double min_objects = 2;    // minimum case weight in at least two branches of a split
  bool prune = true;
  // class weights (cost of misclassifying a case of that class); empty = 1
  std::vector<double> class_weights;
};

class DecisionTree {
 public:
  struct Node {
    int attribute = -1;    // -1: leaf
    double threshold = 0;  // numeric: <= threshold goes to children[0]
    bool nominal = false;
    std::vector<std::unique_ptr<Node>> children;
    std::vector<double> class_weight;  // training weight per class at this node
    int majority = 0;
  };

  DecisionTree() = default;
  DecisionTree(DecisionTree&&) noexcept = default;
  DecisionTree& operator=(DecisionTree&&) noexcept = default;
  DecisionTree(const DecisionTree& o);
  DecisionTree& operator=(const DecisionTree& o);

  bool empty() const { return root_ == nullptr; }
  // Class index for a row (attribute order of the training data).
  int predict(const std::vector<double>& row) const;
  int leaves() const;
  int size() const;  // nodes
  int depth() const;
  // Quinlan-style text:  outlook = sunny
  //                      |   humidity <= 77.5: yes (2.0)
  std::string to_text() const;
  std::string to_json() const;
  static Result<DecisionTree> from_json(const std::string& json);

  const Node* root() const { return root_.get(); }
  const std::vector<std::string>& attribute_names() const { return attribute_names_; }
  const std::vector<std::string>& class_names() const { return class_names_; }

 private:
  friend Result<DecisionTree> train_c45(const TreeDataset&, const C45Params&);
  std::unique_ptr<Node> root_;
  std::vector<std::string> attribute_names_;
  std::vector<std::vector<std::string>> nominal_values_;
  std::vector<std::string> class_names_;
};

// Errors: empty data, ragged rows, labels out of range, non-finite values,
// bad parameters ("invalid_argument" naming the field).
Result<DecisionTree> train_c45(const TreeDataset& data, const C45Params& params = {});

// Upper confidence bound on errors minus observed errors (Quinlan's
// pessimistic estimate, as in C4.5/Weka addErrs): extra errors to add to
// `errors` observed among `n` cases at confidence factor cf.
double pessimistic_extra_errors(double n, double errors, double cf);

// Binary evaluation with class 1 = positive ("merge is correct").
struct BinaryScores {
  int tp = 0, fp = 0, tn = 0, fn = 0;
  double accuracy() const;
  double false_positive_rate() const;  // fp / (fp + tn)
  double true_positive_rate() const;
};

// Stratified k-fold cross-validation (seeded) of C4.5 with `params` on a
// two-class data set.
Result<BinaryScores> cross_validate(const TreeDataset& data, const C45Params& params, int folds,
                                    std::uint64_t seed);

// --- merge classifier --------------------------------------------------

// A data set of merge metrics labelled correct (true) / failed (false).
TreeDataset merge_dataset(const std::vector<MergeMetrics>& metrics,
                          const std::vector<bool>& correct);

struct MergeClassifierCandidate {
  C45Params params;
  BinaryScores cv;
};
struct MergeClassifier {
  DecisionTree tree;
  C45Params params;
  BinaryScores cv;  // cross-validated scores of the chosen parameters
  std::vector<MergeClassifierCandidate> candidates;
  bool accept(const MergeMetrics& m) const;  // tree says "merge"
  std::string report() const;                // parameters, CV figures, tree text
};

// Model selection that keeps false positives lowest: over a grid of
// confidence factors {0.05, 0.1, 0.25, 0.5}, minimum leaf weights {2, 5}
// and failed-merge weights (cost of a false positive) {1, 2, 4}, k-fold
// cross-validation; among candidates whose accuracy is within
// max_accuracy_loss of the best, the lowest FPR wins (ties: accuracy).
// The chosen tree is retrained on all data.
Result<MergeClassifier> select_merge_classifier(const std::vector<MergeMetrics>& metrics,
                                                const std::vector<bool>& correct, int folds = 10,
                                                std::uint64_t seed = 1,
                                                double max_accuracy_loss = 0.03);

}  // namespace grasplab::learning
