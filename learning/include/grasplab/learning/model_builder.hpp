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
};

struct BuildStats {
  int registrations = 0;
  int edges_accepted = 0;
  int merges = 0;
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

// Ground-truth label of a registration between two views with known
// object poses: correct when the recovered transform is within
// max_translation (m, measured at the target's centroid) and max_rotation
// (rad) of the truth, or - for symmetric objects - when the target points
// moved by the estimate lie within max_point_error (m, mean) of the points
// moved by the truth's nearest neighbours in (base cloud + truth-moved
// target). Defaults: 1 cm, 10 degrees, 5 mm.
struct TruthTolerance {
  double max_translation = 0.01;
  double max_rotation = 0.1745;
  double max_point_error = 0.005;
};
bool merge_matches_truth(const PreparedCloud& base, const PreparedCloud& target,
                         const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth,
                         const TruthTolerance& tol = {});

}  // namespace grasplab::learning
