// The learning core's only contact with storage/: loading demonstrations
// (clouds, labels, grasp poses, ground truth) and storing object models,
// model grasps with attempts/successes, merge pairs and learning runs.
// Algorithms stay storage-free; only dataset.cpp includes storage headers.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "grasplab/core/result.hpp"
#include "grasplab/learning/evaluation.hpp"
#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/object_model.hpp"

namespace grasplab::storage {
class Store;
}

namespace grasplab::learning {

struct LoadFilter {
  std::optional<std::int64_t> study_id;
  std::optional<std::string> label;  // exact label
  std::size_t max_views = 100'000;
};

struct LoadedDemonstrations {
  std::vector<View> views;            // labelled demonstrations (grasp = gripper pose, base_link)
  std::vector<TruthView> with_truth;  // those with simulator ground truth
  std::size_t unlabelled = 0;         // skipped: no label yet
};

// Pages through the demonstrations (labelled ones only). Errors: storage's.
Result<LoadedDemonstrations> load_demonstrations(storage::Store& store,
                                                 const LoadFilter& filter = {});

// Stores every model (cloud in frame "model", metadata with member views
// and their view->model transforms) and its grasps, in one transaction.
// Returns the new model ids in order. Model ids in `models` are not used.
Result<std::vector<std::int64_t>> store_models(storage::Store& store,
                                               const std::vector<ObjectModel>& models,
                                               std::optional<std::int64_t> run_id,
                                               std::int64_t now_ms);

// Loads a stored model with its grasps (attempts/successes kept).
Result<ObjectModel> load_model(storage::Store& store, std::int64_t model_id);

// Writes trained grasp statistics back (attempts, successes) by grasp order:
// `grasps[i]` updates the model's i-th stored grasp; extra stored grasps
// not in the list are deleted (zero-success grasps removed by training).
Status store_trained_grasps(storage::Store& store, std::int64_t model_id,
                            const std::vector<std::int64_t>& kept_grasp_ids,
                            const std::vector<ModelGrasp>& kept);

std::string metrics_to_json(const MergeMetrics& m);
Result<MergeMetrics> metrics_from_json(const std::string& json);

// A merge pair between two demonstrations with its metrics; `correct`
// empty = not labelled yet (a researcher labels it on the web page).
// `target_to_base`: the registration that produced the metrics (target view
// coordinates -> base view coordinates, metres), stored as the pair's b_to_a
// (a = base, b = target, frame = the base view's cloud frame) so the merge
// page overlays the clouds as registered; empty = no registration.
Result<std::int64_t> store_merge_pair(
    storage::Store& store, std::int64_t base_demo, std::int64_t target_demo, const MergeMetrics& m,
    std::optional<bool> correct, bool from_simulation, std::int64_t now_ms,
    const std::optional<Eigen::Isometry3d>& target_to_base = std::nullopt);
// Every labelled (yes/no) merge pair: metrics and label.
Result<std::vector<std::pair<MergeMetrics, bool>>> load_labelled_merge_pairs(storage::Store& store);

// Records a finished learning run (kind e.g. "train_merge_tree") with its
// parameters and report (Markdown/JSON text, e.g. the tree's JSON).
Result<std::int64_t> store_learning_run(storage::Store& store, const std::string& kind,
                                        const std::string& parameters_json,
                                        const std::string& report_text, std::int64_t now_ms);

}  // namespace grasplab::learning
