// The learning core on a database, as `grasplab learn ...` runs it: every
// function reads demonstrations / models / merge pairs from the store,
// runs the learning algorithms (with the simulator for grasp trials) and
// records a learning run (storage's LearningRunRepository: kind,
// parameters JSON, status, report text) that the researcher pages list.
//
// Frames: demonstrations in base_link, models in their own "model" frame
// (docs/learning.md). Progress callbacks get (stage, done, total).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/decision_tree.hpp"
#include "grasplab/learning/grasp_learning.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/trials/evaluation_seeds.hpp"
#include "grasplab/trials/fresh_scenes.hpp"
#include "grasplab/trials/merge_pairs.hpp"
#include "grasplab/trials/sim_grasp_tester.hpp"

namespace grasplab::storage {
class Store;
}

namespace grasplab::trials {

using RunProgress = std::function<void(const std::string& stage, int done, int total)>;

// The merge decision the pipeline uses: the tree of the newest succeeded
// "train_merge_tree" run, or the hand-set threshold rule when none exists.
struct MergeDecisionSource {
  learning::MergeDecision decide;
  std::optional<learning::MergeClassifier> classifier;
  std::string source;  // "tree of run N" or "threshold rule"
};
Result<MergeDecisionSource> load_merge_decision(storage::Store& store);

// --- learn build-models ---------------------------------------------------
struct BuildModelsParams {
  learning::LoadFilter filter;
  std::uint64_t seed = 1;
  bool per_label = true;
  std::int64_t now_ms = 0;
};
struct BuildModelsResult {
  std::int64_t run_id = 0;
  std::vector<std::int64_t> model_ids;
  std::size_t views = 0, skipped = 0;
  learning::BuildStats stats;
  std::string decision;
  // demonstrations that merged with nothing else of their label (the
  // graph's outliers, e.g. crowd mislabels): kept out of the stored models
  // and listed in the run's report ("outliers": label and views)
  std::vector<std::int64_t> outlier_views;
};
Result<BuildModelsResult> run_build_models(storage::Store& store, const BuildModelsParams& params,
                                           const RunProgress& progress = {});

// --- learn pairs ------------------------------------------------------------
struct PairsParams {
  learning::LoadFilter filter;
  std::size_t max_pairs = 200;  // 1 .. 100000, seeded sample of same-label pairs
  std::uint64_t seed = 1;
  // Label with simulation ground truth (views without truth are left out)
  // and add up to `similar_pairs` pairs of different but similar objects,
  // wrong merges by definition (merge_pairs.hpp). Otherwise all pairs are
  // stored unlabelled for the researcher's yes/no.
  bool label_from_truth = false;
  std::size_t similar_pairs = 100;  // 0 .. 100000
  learning::TruthTolerance tolerance;
  std::int64_t now_ms = 0;
};
struct PairsResult {
  std::int64_t run_id = 0;
  int proposed = 0, correct = 0, wrong = 0, unlabelled = 0;
  int similar_object = 0, mislabelled = 0;  // of the wrong ones (label_from_truth)
};
Result<PairsResult> run_propose_pairs(storage::Store& store, const PairsParams& params,
                                      const RunProgress& progress = {});

// --- learn train-tree -------------------------------------------------------
enum class PairLabels { kResearcher, kSimulation, kAny };
struct TrainTreeParams {
  PairLabels labels = PairLabels::kAny;
  int folds = 10;  // 2 .. 20
  std::uint64_t seed = 1;
  std::int64_t now_ms = 0;
};
struct TrainTreeResult {
  std::int64_t run_id = 0;
  std::size_t pairs = 0, positives = 0;
  learning::MergeClassifier classifier;
};
Result<TrainTreeResult> run_train_tree(storage::Store& store, const TrainTreeParams& params);

// --- learn train-grasps ----------------------------------------------------
struct TrainGraspsParams {
  std::optional<std::string> label;  // only models of this label
  std::optional<std::int64_t> model_id;
  std::size_t max_grasps = 0;  // 0 = all; else a seeded subset of the model's grasps
  learning::TrainingParams training;
  // objects the simulated trials may place besides the 29 built-in ones:
  // imported meshes (`learn generate --object-file`), found by ground truth name
  std::vector<sim::ObjectSpec> extra_objects;
  // the trials lay the object as its resting rule allows (TrialSceneParams::varied_poses)
  bool varied_poses = false;
  std::int64_t now_ms = 0;
};
struct ModelTraining {
  std::int64_t model_id = 0;
  std::string label, object;
  std::size_t grasps = 0, outliers = 0, kept = 0, removed = 0, high = 0, low = 0;
  int trials = 0, successes = 0;
  double ms_per_trial = 0;
  std::string note;
};
struct TrainGraspsResult {
  std::int64_t run_id = 0;
  std::vector<ModelTraining> models;
  TesterStats tester;
};
// Trains the stored models' grasps with the simulator tester and writes
// the statistics back (zero-success grasps deleted). The simulated object
// of a model is the majority ground-truth object of its member views, or
// the object whose label matches. Errors: storage's; not_found when no
// model matches.
Result<TrainGraspsResult> run_train_grasps(storage::Store& store, const TrainGraspsParams& params,
                                           const RunProgress& progress = {});

// --- learn evaluate ---------------------------------------------------------
struct EvaluateParams {
  std::string out_dir;
  std::uint64_t seed = 1;
  int folds = 10;
  std::size_t max_pairs = 200;          // same-label merge pairs labelled from truth for the tree
  std::size_t max_similar_pairs = 120;  // pairs of different but similar objects (negatives)
  int iterations = 5;                   // recognition sub-sampling
  std::size_t max_grasps = 8;           // grasps trained per model
  int eval_trials = 8;                  // fresh trials per object and grasp source
  // studies (ids); unset = the `learn generate` studies by name
  std::optional<std::int64_t> crowd_study, expert_study, holdout_study, property_crowd_study,
      property_expert_study;
  bool grasps = true;  // the simulator grasp sections (slowest part)
  // Grasp sections: a row for every object of the section's set
  // (ten_objects() for Fig. 14, property_objects() for Fig. 17), also one no
  // study demonstrates (geometric only; the caption says why the learned
  // sources are missing); false = only the labels the studies demonstrate.
  bool every_set_object = true;
  // Grasp sections: Algorithm 2 stops after this many trials per model
  // (8 grasps x N = 3 take ~36 in expectation), 1 .. 100000.
  int max_training_trials = 120;
  // Worker threads for the grasp trials, 1 .. 16: each owns a simulator
  // (one Bullet world and OSMesa context per object). The figures do not
  // depend on it: every trial draws its pose from its own seed.
  int threads = 2;
  SimTesterParams tester;  // per-trial simulator settings (settle, hold, cloud stride)
  // Recognition on fresh scenes (the headline recognition figures): scenes
  // per object set (0 = skip), drawn from the seed set's scene seeds
  // (evaluation_seeds.hpp: the documented figures use the held-out set).
  int fresh_scenes = 6;  // 0 .. 200
  SeedSet seed_set = SeedSet::kTuning;
  // A set of the researcher's own objects (`learn evaluate --object-set`):
  // its objects take the place of the 10 built-in objects in the sections
  // of the 10 objects (merge pairs, recognition, fresh scenes, Fig. 14/15),
  // which are then named "set NAME"; the crowd and expert studies default to
  // the ones `learn generate --object-set NAME` names; the 29-object and
  // property sections run only when their studies are given. Empty = the
  // built-in sets (1 .. 64 objects otherwise, unique names and labels).
  std::string set_name;
  std::vector<sim::ObjectSpec> set_objects;
  // grasp trials and fresh scenes lay objects as their resting rules allow
  // (a set that asks for varied poses); false = upright at a random yaw
  bool varied_poses = false;
  std::int64_t now_ms = 0;
};
// One object and grasp source of the grasp sections (Fig. 14/15/17).
struct GraspObjectResult {
  std::string section;  // "10 objects" | "property objects"
  std::string object;   // label
  std::string source;   // "crowd" | "expert" | "geometric"
  bool has_learned = false;
  std::size_t grasps = 0, outliers = 0, trained = 0, high = 0, low = 0, removed = 0;
  int training_trials = 0, training_successes = 0;
  int eval_trials = 0, eval_successes = 0, eval_recognised = 0, eval_reachable = 0;
  std::map<std::string, int> failures;  // why evaluation trials failed -> count
  std::string note;
  TesterStats stats;   // every trial of this job (training + evaluation)
  double seconds = 0;  // wall time of the job on its thread
  double success() const {
    return eval_trials > 0 ? static_cast<double>(eval_successes) / eval_trials : 0.0;
  }
  double high_ratio() const {
    return trained > 0 ? static_cast<double>(high) / static_cast<double>(trained) : 0.0;
  }
};
struct EvaluateResult {
  std::int64_t run_id = 0;
  std::string report_markdown;
  std::vector<std::pair<std::string, std::string>> headline;  // figure, value
  std::vector<GraspObjectResult> grasps;
  double grasp_seconds = 0;                       // wall time of the grasp sections
  PairSetSummary merge_pairs;                     // the tree's training pairs
  learning::BinaryScores merge_cv;                // cross-validated scores of the chosen tree
  PairPoseSummary pair_poses;                     // strict pose accuracy of those pairs, per object
  std::map<std::string, FreshSceneResult> fresh;  // "10 objects" (or "set NAME"), "29 objects"
};
Result<EvaluateResult> run_evaluate(storage::Store& store, const EvaluateParams& params,
                                    const RunProgress& progress = {});

// Study id by exact name; not_found when absent.
Result<std::int64_t> find_study(storage::Store& store, const std::string& name);

}  // namespace grasplab::trials
