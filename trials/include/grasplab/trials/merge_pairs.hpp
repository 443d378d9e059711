// Merge-pair training sets labelled from simulation ground truth, for the
// C4.5 merge classifier (paper §5.2: 174 labelled registrations of both
// successful and failed merges).
//
// Two kinds of pair, both registered exactly as Algorithm 1 registers a
// candidate edge (the view with more points is the base):
//   same label     views that Algorithm 1 would try to merge: one label.
//                  Correct when both show the same object and the recovered
//                  transform matches the true one (learning::merge_matches_truth,
//                  the strict test: within 1 cm at the target centroid and
//                  10 degrees, up to the object's declared symmetry only);
//                  wrong when the registration failed or is off, or when a
//                  mislabel put two objects under one label.
//   similar object views of two different objects whose size and colour are
//                  close (the nearest objects by principal extents and mean
//                  colour): always a wrong merge, whatever the registration
//                  found. These are the hard negatives a database meets when
//                  labels are wrong or models are built over all views.
// Frames: views in base_link; truth poses object -> base_link.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/evaluation.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/sim/object_spec.hpp"

namespace grasplab::storage {
class Store;
}

namespace grasplab::trials {

// A view with its ground truth: the simulated object, its pose and its
// declared symmetry (learning::TruthView).
using GroundTruthView = learning::TruthView;

// Views of one study (or all) that carry simulation ground truth, with each
// object's symmetry filled in from its spec: one of `objects` by name (a
// library set's), else the built-in catalog's (object_sets.hpp symmetry_of).
// Errors: storage's.
Result<std::vector<GroundTruthView>> load_ground_truth_views(
    storage::Store& store, const learning::LoadFilter& filter,
    const std::vector<sim::ObjectSpec>& objects = {});

enum class PairKind { kSameLabel, kSimilarObject };
const char* to_string(PairKind k);

struct MergePairSetParams {
  std::size_t max_same_label = 200;      // seeded sample of same-label pairs, 0 = none
  std::size_t max_similar_object = 100;  // seeded sample of similar-object pairs, 0 = none
  int similar_objects = 3;               // per object, the nearest other objects used (1 .. 20)
  std::uint64_t seed = 1;
  learning::TruthTolerance tolerance;
  learning::BuildParams build;  // preparation, registration and metric settings
  int threads = 2;              // registrations run in parallel (1 .. 16)
};

struct TruthPair {
  std::int64_t base_view = 0, target_view = 0;
  std::string base_object, target_object;
  PairKind kind = PairKind::kSameLabel;
  learning::MergeMetrics metrics;
  // the recovered registration: target view coordinates -> base view
  // coordinates (both base_link of their view), metres; what `metrics` and
  // `correct` were computed with. Identity when the registration failed.
  Eigen::Isometry3d target_to_base = Eigen::Isometry3d::Identity();
  bool registration_ok = false;
  bool correct = false;
  // same object only: the pose error of the registration against the truth
  // (up to the object's symmetry); empty for two different objects
  std::optional<PoseError> error;
};

struct PairSetSummary {
  int same_label = 0, same_label_correct = 0, mislabelled = 0, similar_object = 0;
  int correct() const { return same_label_correct; }
  int wrong() const { return same_label + similar_object - same_label_correct; }
  std::string to_string() const;
};

// (done, total) after every registration; called from worker threads, one
// call at a time.
using PairProgress = std::function<void(int done, int total)>;

// Samples, registers and labels the pairs. Views whose cloud cannot be
// prepared are skipped. Deterministic for a seed (any thread count).
// Errors: invalid_argument naming the parameter.
Result<std::vector<TruthPair>> label_merge_pairs(const std::vector<GroundTruthView>& views,
                                                 const MergePairSetParams& params,
                                                 PairSetSummary* summary = nullptr,
                                                 const PairProgress& progress = {});

// Strict pose accuracy of the same-object pairs of a labelled set, per
// object: how many pairs recovered the right pose (TruthPair::error within
// the tolerance), the error of the right ones, and the wrong ones by kind.
struct PairPoseRow {
  std::string object;
  ObjectSymmetry symmetry;
  int pairs = 0, right = 0, failed = 0, turned = 0, slid = 0, other = 0;
  std::vector<double> rotation_deg, translation_mm;  // of the right ones
};
struct PairPoseSummary {
  std::map<std::string, PairPoseRow> per_object;
  int pairs = 0, right = 0;
  double right_share() const { return pairs ? static_cast<double>(right) / pairs : 0.0; }
};
PairPoseSummary summarise_pair_poses(const std::vector<TruthPair>& pairs,
                                     const std::vector<GroundTruthView>& views,
                                     const PoseTolerance& tolerance);
// A Markdown table of the summary (per object, then all).
std::string pair_pose_table(const PairPoseSummary& s);

}  // namespace grasplab::trials
