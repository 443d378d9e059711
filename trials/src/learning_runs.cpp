#include "grasplab/trials/learning_runs.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>

#include "grasplab/learning/baseline_planner.hpp"
#include "grasplab/learning/evaluation.hpp"
#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/object_sets.hpp"

namespace grasplab::trials {
namespace {

using Json = nlohmann::json;
using learning::ObjectModel;
using learning::View;

std::string pct(double v) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(1);
  o << 100.0 * v << " %";
  return o.str();
}

// A learning run that is "running" until finish() records its report.
class RunRecord {
 public:
  RunRecord(storage::Store& store, std::string kind, const Json& params, std::int64_t now)
      : store_(store), now_(now) {
    storage::NewLearningRun r;
    r.kind = std::move(kind);
    r.parameters_json = params.dump();
    r.status = storage::RunStatus::running;
    r.created_at_ms = now;
    auto created = store_.runs().create(r);
    if (created) {
      id_ = created->id;
    } else {
      error_ = created.error();
    }
  }
  ~RunRecord() {
    if (id_ > 0 && !finished_)
      (void)store_.runs().finish(id_, storage::RunStatus::failed, now_, "interrupted", {});
  }
  bool ok() const { return id_ > 0; }
  const Error& error() const { return error_; }
  std::int64_t id() const { return id_; }
  Status succeed(const std::string& report) {
    finished_ = true;
    return store_.runs().finish(id_, storage::RunStatus::succeeded, now_, report, {});
  }
  void fail(const Error& e) {
    finished_ = true;
    (void)store_.runs().finish(id_, storage::RunStatus::failed, now_, e.to_string(), {});
  }

 private:
  storage::Store& store_;
  std::int64_t now_;
  std::int64_t id_ = 0;
  bool finished_ = false;
  Error error_;
};

Json filter_json(const learning::LoadFilter& f) {
  Json j;
  if (f.study_id) j["study_id"] = *f.study_id;
  if (f.label) j["label"] = *f.label;
  j["max_views"] = f.max_views;
  return j;
}

// Majority ground-truth object among a model's member views.
std::string truth_object(storage::Store& store, const ObjectModel& m) {
  std::map<std::string, int> votes;
  for (std::int64_t v : m.member_views)
    if (auto gt = store.demonstrations().ground_truth(v)) ++votes[gt->object_name];
  std::string best;
  int n = 0;
  for (const auto& [name, c] : votes)
    if (c > n) best = name, n = c;
  return best;
}

std::vector<learning::ModelGrasp> subset(std::vector<learning::ModelGrasp> grasps, std::size_t k,
                                         std::uint64_t seed) {
  if (k == 0 || grasps.size() <= k) return grasps;
  std::mt19937_64 rng(seed);
  std::shuffle(grasps.begin(), grasps.end(), rng);
  grasps.resize(k);
  return grasps;
}

// Per label, the model with the most member views.
std::map<std::string, ObjectModel> largest_per_label(std::vector<ObjectModel> models) {
  std::map<std::string, ObjectModel> out;
  for (ObjectModel& m : models) {
    auto it = out.find(m.label);
    if (it == out.end() || m.member_views.size() > it->second.member_views.size())
      out[m.label] = std::move(m);
  }
  return out;
}

}  // namespace

Result<std::int64_t> find_study(storage::Store& store, const std::string& name) {
  auto studies = store.studies().list_studies();
  if (!studies) return studies.error();
  for (const storage::Study& s : *studies)
    if (s.name == name) return s.id;
  return make_error("not_found", "no study named '" + name + "'", "study");
}

Result<MergeDecisionSource> load_merge_decision(storage::Store& store) {
  auto runs = store.runs().list(200);
  if (!runs) return runs.error();
  for (const storage::LearningRun& r : *runs) {
    if (r.kind != "train_merge_tree" || r.status != storage::RunStatus::succeeded) continue;
    auto full = store.runs().get(r.id);
    if (!full) return full.error();
    const Json j = Json::parse(full->report_text, nullptr, false);
    if (j.is_discarded() || !j.contains("tree") || !j["tree"].is_string()) continue;
    auto tree = learning::DecisionTree::from_json(j["tree"].get<std::string>());
    if (!tree) continue;
    MergeDecisionSource out;
    learning::MergeClassifier c;
    c.tree = std::move(tree.value());
    out.decide = learning::tree_decision(c);
    out.classifier = std::move(c);
    out.source = "tree of run " + std::to_string(r.id);
    return out;
  }
  MergeDecisionSource out;
  out.decide = learning::threshold_decision();
  out.source = "threshold rule";
  return out;
}

// ---------------------------------------------------------------- build-models
Result<BuildModelsResult> run_build_models(storage::Store& store, const BuildModelsParams& p,
                                           const RunProgress& progress) {
  Json pj = filter_json(p.filter);
  pj["seed"] = p.seed;
  pj["per_label"] = p.per_label;
  RunRecord run(store, "build_models", pj, p.now_ms);
  if (!run.ok()) return run.error();
  BuildModelsResult out;
  out.run_id = run.id();
  auto fail = [&](const Error& e) -> Result<BuildModelsResult> {
    run.fail(e);
    return e;
  };
  auto loaded = learning::load_demonstrations(store, p.filter);
  if (!loaded) return fail(loaded.error());
  out.views = loaded->views.size();
  if (loaded->views.empty())
    return fail(make_error("not_found", "no labelled demonstrations match", "db"));
  auto decision = load_merge_decision(store);
  if (!decision) return fail(decision.error());
  out.decision = decision->source;
  learning::BuildParams bp;
  bp.seed = p.seed;
  bp.per_label = p.per_label;
  if (progress) progress("build models", 0, 1);
  std::vector<std::int64_t> skipped;
  auto models = learning::build_models(loaded->views, decision->decide, bp, &out.stats, &skipped);
  if (!models) return fail(models.error());
  if (progress) progress("build models", 1, 1);
  out.skipped = skipped.size();
  auto ids = learning::store_models(store, *models, run.id(), p.now_ms);
  if (!ids) return fail(ids.error());
  out.model_ids = *ids;
  Json report;
  report["views"] = out.views;
  report["skipped"] = out.skipped;
  report["models"] = out.model_ids;
  report["registrations"] = out.stats.registrations;
  report["merges"] = out.stats.merges;
  report["seconds"] = out.stats.seconds;
  report["decision"] = out.decision;
  if (Status st = run.succeed(report.dump()); !st) return st.error();
  return out;
}

// ---------------------------------------------------------------- pairs
Result<PairsResult> run_propose_pairs(storage::Store& store, const PairsParams& p,
                                      const RunProgress& progress) {
  if (p.max_pairs < 1 || p.max_pairs > 100000)
    return make_error("invalid_argument", "max pairs must be 1 .. 100000", "max_pairs");
  Json pj = filter_json(p.filter);
  pj["max_pairs"] = p.max_pairs;
  pj["seed"] = p.seed;
  pj["label_from_truth"] = p.label_from_truth;
  RunRecord run(store, "propose_merge_pairs", pj, p.now_ms);
  if (!run.ok()) return run.error();
  PairsResult out;
  out.run_id = run.id();
  auto fail = [&](const Error& e) -> Result<PairsResult> {
    run.fail(e);
    return e;
  };
  auto loaded = learning::load_demonstrations(store, p.filter);
  if (!loaded) return fail(loaded.error());
  std::map<std::int64_t, Eigen::Isometry3d> truth;
  for (const learning::TruthView& t : loaded->with_truth) truth[t.view.id] = t.object_to_base;
  const learning::BuildParams bp;
  std::vector<learning::PreparedCloud> prepared(loaded->views.size());
  std::vector<bool> usable(loaded->views.size(), false);
  for (std::size_t i = 0; i < loaded->views.size(); ++i) {
    auto pc = learning::prepare_cloud(loaded->views[i].cloud, bp.prepare);
    if (pc) {
      prepared[i] = std::move(pc.value());
      usable[i] = true;
    }
  }
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t a = 0; a < loaded->views.size(); ++a)
    for (std::size_t b = a + 1; b < loaded->views.size(); ++b)
      if (usable[a] && usable[b] && loaded->views[a].label == loaded->views[b].label)
        pairs.emplace_back(a, b);
  std::mt19937_64 rng(p.seed);
  std::shuffle(pairs.begin(), pairs.end(), rng);
  if (pairs.size() > p.max_pairs) pairs.resize(p.max_pairs);
  int done = 0;
  for (auto [a, b] : pairs) {
    auto reg = learning::register_clouds(prepared[a], prepared[b], bp.registration);
    if (!reg) return fail(reg.error());
    const learning::MergeMetrics m =
        learning::compute_merge_metrics(prepared[a], prepared[b], reg->target_to_base, bp.delta);
    std::optional<bool> correct;
    const View& va = loaded->views[a];
    const View& vb = loaded->views[b];
    if (p.label_from_truth && truth.count(va.id) && truth.count(vb.id)) {
      const Eigen::Isometry3d t = truth[va.id] * truth[vb.id].inverse();
      correct = reg->ok && learning::merge_matches_truth(prepared[a], prepared[b],
                                                         reg->target_to_base, t, p.tolerance);
    }
    auto id =
        learning::store_merge_pair(store, va.id, vb.id, m, correct, correct.has_value(), p.now_ms);
    if (!id) return fail(id.error());
    ++out.proposed;
    if (!correct)
      ++out.unlabelled;
    else if (*correct)
      ++out.correct;
    else
      ++out.wrong;
    if (progress) progress("register pairs", ++done, static_cast<int>(pairs.size()));
  }
  Json report{{"proposed", out.proposed},
              {"correct", out.correct},
              {"wrong", out.wrong},
              {"unlabelled", out.unlabelled}};
  if (Status st = run.succeed(report.dump()); !st) return st.error();
  return out;
}

// ---------------------------------------------------------------- train-tree
Result<TrainTreeResult> run_train_tree(storage::Store& store, const TrainTreeParams& p) {
  if (p.folds < 2 || p.folds > 20)
    return make_error("invalid_argument", "folds must be 2 .. 20", "folds");
  const char* labels = p.labels == PairLabels::kResearcher   ? "researcher"
                       : p.labels == PairLabels::kSimulation ? "simulation"
                                                             : "any";
  RunRecord run(store, "train_merge_tree",
                Json{{"labels", labels}, {"folds", p.folds}, {"seed", p.seed}}, p.now_ms);
  if (!run.ok()) return run.error();
  auto fail = [&](const Error& e) -> Result<TrainTreeResult> {
    run.fail(e);
    return e;
  };
  std::vector<learning::MergeMetrics> metrics;
  std::vector<bool> correct;
  std::int64_t after = 0;
  for (int page = 0; page < 1000; ++page) {
    auto rows = store.models().list_merge_pairs(std::nullopt, after, 1000);
    if (!rows) return fail(rows.error());
    if (rows->empty()) break;
    for (const storage::MergePair& mp : *rows) {
      after = mp.id;
      if (mp.label == storage::MergeLabel::unknown) continue;
      if (p.labels == PairLabels::kResearcher && mp.source != storage::LabelSource::researcher)
        continue;
      if (p.labels == PairLabels::kSimulation && mp.source != storage::LabelSource::simulation)
        continue;
      auto m = learning::metrics_from_json(mp.metrics_json);
      if (!m) continue;
      metrics.push_back(*m);
      correct.push_back(mp.label == storage::MergeLabel::yes);
    }
  }
  TrainTreeResult out;
  out.run_id = run.id();
  out.pairs = metrics.size();
  out.positives = static_cast<std::size_t>(std::count(correct.begin(), correct.end(), true));
  if (out.pairs < 10 || out.positives == 0 || out.positives == out.pairs)
    return fail(make_error("invalid_argument",
                           "need at least 10 labelled merge pairs of both kinds (have " +
                               std::to_string(out.pairs) + ", " + std::to_string(out.positives) +
                               " correct); run 'grasplab learn pairs' and label them",
                           "labels"));
  const int folds =
      std::min<int>(p.folds, static_cast<int>(std::min(out.positives, out.pairs - out.positives)));
  auto c = learning::select_merge_classifier(metrics, correct, std::max(2, folds), p.seed);
  if (!c) return fail(c.error());
  out.classifier = std::move(c.value());
  Json report{{"tree", out.classifier.tree.to_json()},
              {"text", out.classifier.report()},
              {"pairs", out.pairs},
              {"positives", out.positives},
              {"accuracy", out.classifier.cv.accuracy()},
              {"false_positive_rate", out.classifier.cv.false_positive_rate()}};
  if (Status st = run.succeed(report.dump()); !st) return st.error();
  return out;
}

// ---------------------------------------------------------------- train-grasps
Result<TrainGraspsResult> run_train_grasps(storage::Store& store, const TrainGraspsParams& p,
                                           const RunProgress& progress) {
  Json pj{{"max_grasps", p.max_grasps}, {"epsilon", p.training.epsilon},
          {"decay", p.training.decay},  {"attempts_per_grasp", p.training.attempts_per_grasp},
          {"seed", p.training.seed},    {"max_trials", p.training.max_trials}};
  if (p.label) pj["label"] = *p.label;
  if (p.model_id) pj["model_id"] = *p.model_id;
  auto summaries = store.models().list_models();
  if (!summaries) return summaries.error();
  std::vector<std::int64_t> ids;
  for (const storage::ObjectModelSummary& s : *summaries)
    if ((!p.label || s.label == *p.label) && (!p.model_id || s.id == *p.model_id))
      ids.push_back(s.id);
  if (ids.empty()) return make_error("not_found", "no stored model matches", "model");
  RunRecord run(store, "grasp_training", pj, p.now_ms);
  if (!run.ok()) return run.error();
  auto fail = [&](const Error& e) -> Result<TrainGraspsResult> {
    run.fail(e);
    return e;
  };
  TrainGraspsResult out;
  out.run_id = run.id();
  SimGraspTester tester(twenty_nine_objects());
  int done = 0;
  for (std::int64_t id : ids) {
    auto model = learning::load_model(store, id);
    if (!model) return fail(model.error());
    auto stored = store.models().list_grasps(id);
    if (!stored) return fail(stored.error());
    ModelTraining mt;
    mt.model_id = id;
    mt.label = model->label;
    mt.grasps = model->grasps.size();
    mt.object = truth_object(store, *model);
    if (!mt.object.empty()) tester.set_object_for_label(model->label, mt.object);
    if (auto o = tester.object_for(*model); !o) {
      mt.note = o.error().message;
      out.models.push_back(mt);
      continue;
    } else {
      mt.object = *o;
    }
    // remember each grasp's stored id through filtering and training
    std::vector<learning::ModelGrasp> grasps = model->grasps;
    for (std::size_t i = 0; i < grasps.size(); ++i)
      grasps[i].source_view = static_cast<std::int64_t>(i);
    std::vector<learning::ModelGrasp> removed;
    std::vector<learning::ModelGrasp> kept =
        learning::filter_outlier_grasps(*model, grasps, learning::kPr2GripperOpening / 2, &removed);
    mt.outliers = removed.size();
    std::vector<learning::ModelGrasp> untried;  // left out by --max-grasps: kept as they are
    if (p.max_grasps > 0 && kept.size() > p.max_grasps) {
      std::vector<learning::ModelGrasp> chosen =
          subset(kept, p.max_grasps, p.training.seed + static_cast<std::uint64_t>(id));
      for (const learning::ModelGrasp& g : kept) {
        const bool in = std::any_of(chosen.begin(), chosen.end(),
                                    [&](const auto& c) { return c.source_view == g.source_view; });
        if (!in) untried.push_back(g);
      }
      kept = std::move(chosen);
    }
    const TesterStats before = tester.stats();
    std::vector<std::int64_t> kept_ids;
    std::vector<learning::ModelGrasp> trained;
    if (!kept.empty()) {
      auto rep = learning::train_grasps(*model, kept, tester, p.training);
      if (!rep) return fail(rep.error());
      // grasps a short run (--trials) never tried stay as they were
      std::vector<learning::ModelGrasp> keep = rep->grasps;
      for (const learning::ModelGrasp& g : rep->removed)
        if (g.attempts == 0) keep.push_back(g);
      keep.insert(keep.end(), untried.begin(), untried.end());
      for (learning::ModelGrasp& g : keep) {
        const auto idx = static_cast<std::size_t>(g.source_view);
        kept_ids.push_back((*stored)[idx].id);
        g.source_view = (*stored)[idx].source_demonstration_id.value_or(-1);
        trained.push_back(g);
      }
      mt.kept = rep->grasps.size();
      mt.removed = static_cast<std::size_t>(
          std::count_if(rep->removed.begin(), rep->removed.end(),
                        [](const learning::ModelGrasp& g) { return g.attempts > 0; }));
      mt.high = rep->high_count;
      mt.low = rep->low_count;
      mt.trials = static_cast<int>(rep->trials.size());
      for (const auto& t : rep->trials) mt.successes += t.success;
    }
    const TesterStats after = tester.stats();
    const int n = after.trials - before.trials;
    mt.ms_per_trial = n > 0 ? (after.total_ms - before.total_ms) / n : 0.0;
    if (Status st = learning::store_trained_grasps(store, id, kept_ids, trained); !st)
      return fail(st.error());
    out.models.push_back(mt);
    if (progress) progress("train grasps", ++done, static_cast<int>(ids.size()));
  }
  out.tester = tester.stats();
  Json report = Json::array();
  for (const ModelTraining& m : out.models)
    report.push_back({{"model_id", m.model_id},
                      {"label", m.label},
                      {"object", m.object},
                      {"grasps", m.grasps},
                      {"outliers", m.outliers},
                      {"kept", m.kept},
                      {"removed", m.removed},
                      {"high", m.high},
                      {"low", m.low},
                      {"trials", m.trials},
                      {"successes", m.successes},
                      {"ms_per_trial", m.ms_per_trial},
                      {"note", m.note}});
  if (Status st =
          run.succeed(Json{{"models", report}, {"ms_per_trial", out.tester.mean_ms()}}.dump());
      !st)
    return st.error();
  return out;
}

// ---------------------------------------------------------------- evaluate
namespace {

struct GraspEval {
  double learned = 0;     // success of the best learned grasp on fresh trials
  double high_ratio = 0;  // high-probability grasps / grasps after the outlier filter
  double baseline = 0;
  bool has_learned = false;
};

// Trains the object's model grasps with the simulator (Algorithm 2) and
// tries the best one on `trials` fresh poses.
GraspEval evaluate_learned(SimGraspTester& tester, const ObjectModel& model,
                           const EvaluateParams& p, std::uint64_t seed) {
  GraspEval e;
  std::vector<learning::ModelGrasp> kept =
      learning::filter_outlier_grasps(model, model.grasps, learning::kPr2GripperOpening / 2);
  kept = subset(std::move(kept), p.max_grasps, seed);
  if (kept.empty()) return e;
  learning::TrainingParams tp;
  tp.seed = seed;
  tp.max_trials = 400;
  auto rep = learning::train_grasps(model, kept, tester, tp);
  if (!rep) return e;
  e.has_learned = true;
  e.high_ratio = static_cast<double>(rep->high_count) / static_cast<double>(kept.size());
  if (rep->grasps.empty()) return e;
  int ok = 0;
  for (int t = 0; t < p.eval_trials; ++t)
    ok += tester.run_model_trial(model, rep->grasps.front(), seed * 7777 + 500000 + t).success;
  e.learned = static_cast<double>(ok) / p.eval_trials;
  return e;
}

double evaluate_baseline(SimGraspTester& tester, const std::string& object, int trials,
                         std::uint64_t seed) {
  const SimGraspTester::ScenePlanner planner = [](const PlacedObject& placed, sim::Environment&) {
    std::vector<Eigen::Isometry3d> out;
    auto grasps = learning::plan_geometric_grasps(placed.cloud);
    if (grasps)
      for (const learning::BaselineGrasp& g : *grasps) out.push_back(g.pose);
    return out;
  };
  int ok = 0;
  for (int t = 0; t < trials; ++t)
    ok += tester.run_planned_trial(object, planner, seed * 7777 + 900000 + t).success;
  return static_cast<double>(ok) / trials;
}

Result<std::vector<View>> study_views(storage::Store& store, std::optional<std::int64_t> id,
                                      std::vector<learning::TruthView>* truth = nullptr) {
  if (!id) return std::vector<View>{};
  learning::LoadFilter f;
  f.study_id = id;
  auto loaded = learning::load_demonstrations(store, f);
  if (!loaded) return loaded.error();
  if (truth) *truth = loaded->with_truth;
  return loaded->views;
}

// Views of labels with at least `n` views (sub-sampling needs a train and a
// test view of every label); `dropped` counts the others.
std::vector<View> labels_with_at_least(const std::vector<View>& views, std::size_t n,
                                       std::size_t& dropped) {
  std::map<std::string, std::size_t> count;
  for (const View& v : views) ++count[v.label];
  std::vector<View> out;
  dropped = 0;
  for (const View& v : views) {
    if (count[v.label] >= n)
      out.push_back(v);
    else
      ++dropped;
  }
  return out;
}

std::optional<std::int64_t> study_or(storage::Store& store, std::optional<std::int64_t> given,
                                     const std::string& name) {
  if (given) return given;
  auto id = find_study(store, name);
  if (id) return *id;
  return std::nullopt;
}

}  // namespace

Result<EvaluateResult> run_evaluate(storage::Store& store, const EvaluateParams& p,
                                    const RunProgress& progress) {
  if (p.out_dir.empty())
    return make_error("invalid_argument", "an output directory is needed", "out");
  if (p.iterations < 1 || p.iterations > 50)
    return make_error("invalid_argument", "iterations must be 1 .. 50", "iterations");
  if (p.eval_trials < 1 || p.eval_trials > 1000)
    return make_error("invalid_argument", "eval trials must be 1 .. 1000", "eval_trials");
  if (p.folds < 2 || p.folds > 20)
    return make_error("invalid_argument", "folds must be 2 .. 20", "folds");
  const auto crowd = study_or(store, p.crowd_study, "simulated crowd (10 objects)");
  const auto expert = study_or(store, p.expert_study, "simulated expert (10 objects)");
  const auto holdout = study_or(store, p.holdout_study, "simulated crowd (29 objects)");
  const auto pcrowd = study_or(store, p.property_crowd_study, "simulated crowd (properties)");
  const auto pexpert = study_or(store, p.property_expert_study, "simulated expert (properties)");
  Json pj{{"out", p.out_dir},
          {"seed", p.seed},
          {"folds", p.folds},
          {"max_pairs", p.max_pairs},
          {"iterations", p.iterations},
          {"max_grasps", p.max_grasps},
          {"eval_trials", p.eval_trials},
          {"grasps", p.grasps}};
  using Named = std::pair<const char*, std::optional<std::int64_t>>;
  for (const Named& nv :
       {Named{"crowd_study", crowd}, Named{"expert_study", expert}, Named{"holdout_study", holdout},
        Named{"property_crowd_study", pcrowd}, Named{"property_expert_study", pexpert}})
    if (nv.second) pj[nv.first] = *nv.second;
  RunRecord run(store, "evaluate", pj, p.now_ms);
  if (!run.ok()) return run.error();
  auto fail = [&](const Error& e) -> Result<EvaluateResult> {
    run.fail(e);
    return e;
  };
  EvaluateResult out;
  out.run_id = run.id();
  learning::ReportData rd;
  rd.title = "grasplab learning evaluation (simulated data)";
  const auto t_start = std::chrono::steady_clock::now();

  std::vector<learning::TruthView> crowd_truth;
  auto crowd_views = study_views(store, crowd, &crowd_truth);
  if (!crowd_views) return fail(crowd_views.error());
  rd.notes.push_back({"recognition data", crowd ? std::to_string(crowd_views->size()) +
                                                      " crowd demonstrations (study " +
                                                      std::to_string(*crowd) + ")"
                                                : "none: run 'grasplab learn generate --objects 10 "
                                                  "--profile crowd'"});

  // merge classifier from simulation-labelled pairs (cross-validated)
  learning::MergeDecision decide = learning::threshold_decision();
  std::optional<learning::MergeClassifier> classifier;
  const learning::BuildParams bp;
  if (crowd_truth.size() >= 4) {
    if (progress) progress("merge pairs (ground truth)", 0, 1);
    auto pairs = learning::label_pairs_from_truth(crowd_truth, bp, p.max_pairs, p.seed);
    if (!pairs) return fail(pairs.error());
    std::vector<learning::MergeMetrics> m;
    std::vector<bool> c;
    for (const learning::LabelledPair& lp : *pairs) {
      m.push_back(lp.metrics);
      c.push_back(lp.correct);
    }
    const auto pos = static_cast<std::size_t>(std::count(c.begin(), c.end(), true));
    if (progress) progress("merge pairs (ground truth)", 1, 1);
    if (pos >= 2 && m.size() - pos >= 2) {
      const int folds = std::min<int>(p.folds, static_cast<int>(std::min(pos, m.size() - pos)));
      auto sel = learning::select_merge_classifier(m, c, folds, p.seed);
      if (!sel) return fail(sel.error());
      classifier = std::move(sel.value());
      decide = learning::tree_decision(*classifier);
      rd.notes.push_back({"merge pairs", std::to_string(m.size()) + " same-label pairs, " +
                                             std::to_string(pos) + " correct by ground truth"});
      out.headline.push_back({"merge tree accuracy (CV)", pct(classifier->cv.accuracy())});
      out.headline.push_back(
          {"merge tree false positive rate (CV)", pct(classifier->cv.false_positive_rate())});
    }
  }
  rd.classifier = classifier ? &*classifier : nullptr;

  // recognition: repeated random sub-sampling on the 10 objects
  std::optional<learning::SubsamplingResult> sub;
  std::size_t dropped = 0;
  *crowd_views = labels_with_at_least(*crowd_views, 2, dropped);
  if (dropped > 0)
    rd.notes.push_back(
        {"recognition data",
         std::to_string(dropped) + " demonstrations of labels seen only once left out"});
  if (crowd_views->size() >= 4) {
    if (progress) progress("recognition sub-sampling", 0, p.iterations);
    learning::RecognitionEvalParams rp;
    rp.iterations = p.iterations;
    rp.seed = p.seed;
    auto r = learning::evaluate_recognition_subsampling(*crowd_views, decide, rp);
    if (!r) return fail(r.error());
    sub = std::move(r.value());
    if (progress) progress("recognition sub-sampling", p.iterations, p.iterations);
    out.headline.push_back(
        {"recognition, 10 objects (sub-sampling)", pct(sub->mean) + " ± " + pct(sub->sd)});
  }
  rd.subsampling = sub ? &*sub : nullptr;

  // holdout with swap on the 29-object set
  std::optional<learning::HoldoutResult> hold;
  auto hold_views = study_views(store, holdout);
  if (!hold_views) return fail(hold_views.error());
  *hold_views = labels_with_at_least(*hold_views, 2, dropped);
  if (hold_views->size() >= 4) {
    if (progress) progress("holdout with swap", 0, 1);
    learning::RecognitionEvalParams rp;
    rp.seed = p.seed;
    auto r = learning::evaluate_holdout_swap(*hold_views, decide, rp);
    if (!r) return fail(r.error());
    hold = std::move(r.value());
    if (progress) progress("holdout with swap", 1, 1);
    std::set<std::string> labels;
    for (const View& v : *hold_views) labels.insert(v.label);
    rd.notes.push_back({"holdout data", std::to_string(hold_views->size()) + " demonstrations of " +
                                            std::to_string(labels.size()) + " labels"});
    out.headline.push_back(
        {"recognition, holdout with swap (" + std::to_string(labels.size()) + " labels)",
         pct(hold->mean)});
  } else {
    rd.notes.push_back({"holdout data", "none: run 'grasplab learn generate --objects 29'"});
  }
  rd.holdout = hold ? &*hold : nullptr;

  // grasps: crowd vs expert vs the geometric baseline
  if (p.grasps) {
    SimGraspTester tester(twenty_nine_objects());
    struct Source {
      const char* name;
      std::vector<View> views;
    };
    auto grasp_rows = [&](std::optional<std::int64_t> crowd_id,
                          std::optional<std::int64_t> expert_id, const std::string& stage,
                          std::vector<learning::GraspSuccessRow>& success,
                          std::vector<learning::GraspSuccessRow>& high) -> Status {
      std::vector<Source> sources;
      using Named = std::pair<const char*, std::optional<std::int64_t>>;
      for (const Named& nv : {Named{"crowd", crowd_id}, Named{"expert", expert_id}}) {
        auto v = study_views(store, nv.second);
        if (!v) return v.error();
        if (!v->empty()) sources.push_back({nv.first, std::move(v.value())});
      }
      if (sources.empty()) return ok_status();
      // objects: every label of the sources that the simulator knows
      std::set<std::string> objects;
      for (const Source& s : sources)
        for (const View& v : s.views)
          if (object_by_label(v.label)) objects.insert(v.label);
      std::map<std::string, std::map<std::string, ObjectModel>> models;
      for (const Source& s : sources) {
        learning::BuildParams b;
        b.seed = p.seed;
        auto built = learning::build_models(s.views, decide, b);
        if (!built) return built.error();
        models[s.name] = largest_per_label(std::move(built.value()));
      }
      const int total = static_cast<int>(objects.size());
      int done = 0;
      for (const std::string& label : objects) {
        learning::GraspSuccessRow row, hrow;
        row.object = hrow.object = label;
        const std::uint64_t seed = p.seed * 131 + static_cast<std::uint64_t>(done);
        for (const Source& s : sources) {
          auto it = models[s.name].find(label);
          if (it == models[s.name].end()) continue;
          const GraspEval e = evaluate_learned(tester, it->second, p, seed);
          if (!e.has_learned) continue;
          row.success[s.name] = e.learned;
          hrow.success[s.name] = e.high_ratio;
        }
        auto spec = object_by_label(label);
        if (spec)
          row.success["geometric"] = evaluate_baseline(tester, spec->name, p.eval_trials, seed);
        success.push_back(row);
        if (!hrow.success.empty()) high.push_back(hrow);
        if (progress) progress(stage, ++done, total);
      }
      return ok_status();
    };
    std::vector<learning::GraspSuccessRow> high, prop_success, prop_high;
    if (Status st = grasp_rows(crowd, expert, "grasp trials (10 objects)", rd.grasp_success, high);
        !st)
      return fail(st.error());
    if (Status st =
            grasp_rows(pcrowd, pexpert, "grasp trials (property objects)", prop_success, prop_high);
        !st)
      return fail(st.error());
    rd.grasp_success_text =
        "Fig. 14: success of the highest-probability learned grasp on " +
        std::to_string(p.eval_trials) +
        " fresh simulated trials per object (object at a new random pose, head-camera "
        "segmentation, recognition, grasp moved into the scene, reach, approach, close, lift), "
        "for grasps learned from crowd and expert demonstrations (epsilon-greedy training, at "
        "most " +
        std::to_string(p.max_grasps) +
        " grasps per model), and for the geometric baseline planner that sees only the segmented "
        "cloud.";
    if (!high.empty())
      rd.bar_sections.push_back(
          {"High-probability grasps (Fig. 15)",
           "Share of each model's grasps (after the outlier filter) whose trained success "
           "probability is above 0.5.",
           "high_probability.svg", high});
    if (!prop_success.empty())
      rd.bar_sections.push_back(
          {"Objects with non-visual properties (Fig. 17)",
           "Grasp success where what matters cannot be seen: the slippery bottle body (grippable "
           "neck), the hammer's heavy head (off-centre mass), the toy's detachable hat, the "
           "flower's fragile blossom and the truck's free wheels. Learned grasps come from the "
           "demonstrations; the geometric planner sees only the cloud.",
           "property_objects.svg", prop_success});
    auto mean_of = [](const std::vector<learning::GraspSuccessRow>& rows, const std::string& k) {
      double s = 0;
      int n = 0;
      for (const auto& r : rows)
        if (auto it = r.success.find(k); it != r.success.end()) s += it->second, ++n;
      return n > 0 ? s / n : -1.0;
    };
    for (const char* k : {"crowd", "expert", "geometric"}) {
      const double m = mean_of(rd.grasp_success, k);
      if (m >= 0)
        out.headline.push_back({std::string("grasp success, ") + k + " (mean of objects)", pct(m)});
      int over = 0, n = 0;
      for (const auto& r : rd.grasp_success)
        if (auto it = r.success.find(k); it != r.success.end()) ++n, over += it->second >= 0.8;
      if (n > 0 && std::string(k) != "geometric")
        out.headline.push_back({std::string("objects with >= 80 % success, ") + k,
                                std::to_string(over) + " of " + std::to_string(n)});
    }
    for (const char* k : {"crowd", "expert", "geometric"}) {
      const double m = mean_of(prop_success, k);
      if (m >= 0)
        out.headline.push_back({std::string("property objects, ") + k + " (mean)", pct(m)});
    }
    const TesterStats& ts = tester.stats();
    if (ts.trials > 0) {
      out.headline.push_back({"simulated grasp trials", std::to_string(ts.trials)});
      std::ostringstream ms;
      ms.setf(std::ios::fixed);
      ms.precision(0);
      ms << ts.mean_ms() << " ms (place " << ts.place_ms / ts.trials << ", segment "
         << ts.segment_ms / ts.trials << ", recognise " << ts.recognise_ms / ts.trials
         << ", execute " << ts.execute_ms / ts.trials << ")";
      out.headline.push_back({"ms per trial", ms.str()});
      out.headline.push_back(
          {"trials recognised", pct(static_cast<double>(ts.recognised) / ts.trials)});
    }
  }
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  std::ostringstream el;
  el.setf(std::ios::fixed);
  el.precision(1);
  el << secs << " s";
  out.headline.push_back({"evaluation time", el.str()});
  for (const auto& [k, v] : out.headline) rd.notes.push_back({k, v});
  auto md = learning::write_report(rd, p.out_dir);
  if (!md) return fail(md.error());
  out.report_markdown = *md;
  if (Status st = run.succeed(out.report_markdown); !st) return st.error();
  return out;
}

}  // namespace grasplab::trials
