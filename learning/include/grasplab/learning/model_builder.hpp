// Graph-based object model construction (paper Algorithm 1).
//
// Nodes start as one model per view. Every pair (a, b) is registered (b
// onto a) and an edge is added when the merge decision accepts the merge
// metrics. Then, until no edge is left: a seeded random edge is popped, its
// two nodes are merged with the edge's registration (the larger node is the
// base, so the model frame of big models is stable), both nodes and their
// edges are removed, and edges from the merged node to every remaining node
// are tested again. Grasps and member-view transforms are composed with each
// merge transform, so they stay exact in the model frame.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "grasplab/core/pose_truth.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/learning/decision_tree.hpp"
#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/object_model.hpp"

namespace grasplab::learning {

// Decides whether a registered pair is a successful merge.
using MergeDecision = std::function<bool(const MergeMetrics&, const RegistrationResult&)>;

// A hand-set rule for when no trained tree exists: registration ok,
// overlap >= min_overlap, distance error <= max_distance (m), colour error
// <= max_colour.
MergeDecision threshold_decision(double min_overlap = 0.6, double max_distance = 0.004,
                                 double max_colour = 40.0);
// The trained C4.5 tree (copied into the decision); registration must be ok.
MergeDecision tree_decision(const MergeClassifier& classifier);

struct BuildParams {
  PrepareParams prepare;
  RegistrationParams registration;
  double delta = kDefaultDelta;  // metrics threshold (m)
  double merged_voxel = 0.006;   // voxel of merged model clouds (m)
  bool per_label = true;         // one graph per label, else one graph over all views
  std::uint64_t seed = 1;        // random edge choice
  std::int64_t first_model_id = 1;
  // a candidate merge whose moved target reaches more than this (m) below
  // the base's lowest point is refused: both rest on the same table
  double max_below_support = 0.015;
};

struct BuildStats {
  int registrations = 0;
  int edges_accepted = 0;
  int merges = 0;
  int implausible = 0;  // registrations refused as physically impossible
  double seconds = 0;
};

// Builds models from views. Views that fail preparation (too few points
// ...) are skipped and counted in `skipped`. Errors: duplicate view ids,
// invalid parameters.
Result<std::vector<ObjectModel>> build_models(const std::vector<View>& views,
                                              const MergeDecision& decide,
                                              const BuildParams& params = {},
                                              BuildStats* stats = nullptr,
                                              std::vector<std::int64_t>* skipped = nullptr);

// Merges new views into existing models (existing models are nodes too);
// returns the updated model list (merged models keep the id of their base).
Result<std::vector<ObjectModel>> add_views(std::vector<ObjectModel> models,
                                           const std::vector<View>& views,
                                           const MergeDecision& decide,
                                           const BuildParams& params = {},
                                           BuildStats* stats = nullptr,
                                           std::vector<std::int64_t>* skipped = nullptr);

// Views that do not merge with the rest of their label are the graph's
// outliers: a crowd mislabel (a book labelled "truck") ends as a small model
// of its own that would later answer "truck" for books. Per label, a model
// is an outlier when the label has at least `min_label_views` views and the
// model holds fewer than `min_share` of them and fewer views than the
// label's largest model; a label with a single view has no outliers.
struct OutlierParams {
  double min_share = 0.25;          // (0, 1]
  std::size_t min_label_views = 4;  // labels with fewer views keep every model
};
struct SplitModels {
  std::vector<ObjectModel> kept;      // the models recognition and grasping use
  std::vector<ObjectModel> outliers;  // kept out; reported to the researcher
};
SplitModels split_outlier_models(std::vector<ObjectModel> models, const OutlierParams& p = {});

// Ground-truth label of a registration between two views with known object
// poses: the strict test (core/pose_truth.hpp). The registration `estimate`
// (target view -> base view) implies the object's pose in the base view,
// estimate * target_object; it is correct when that pose is within
// max_translation (m, at the target cloud's centroid) and max_rotation (rad)
// of base_object up to the object's declared symmetry (shape and colour).
// No on-surface fallback: a truck turned end for end, a book with spine and
// page ends swapped or a slid book lies on its own surface and is wrong.
// Defaults: 1 cm, 10 degrees.
using TruthTolerance = PoseTolerance;
PoseError merge_pose_error(const PreparedCloud& target, const Eigen::Isometry3d& estimate,
                           const Eigen::Isometry3d& base_object,
                           const Eigen::Isometry3d& target_object, const ObjectSymmetry& symmetry);
bool merge_matches_truth(const PreparedCloud& target, const Eigen::Isometry3d& estimate,
                         const Eigen::Isometry3d& base_object,
                         const Eigen::Isometry3d& target_object, const ObjectSymmetry& symmetry,
                         const TruthTolerance& tol = {});

}  // namespace grasplab::learning
