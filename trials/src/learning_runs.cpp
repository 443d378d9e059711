#include "grasplab/trials/learning_runs.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <tuple>

#include "grasplab/learning/baseline_planner.hpp"
#include "grasplab/learning/evaluation.hpp"
#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/evaluation_seeds.hpp"
#include "grasplab/trials/fresh_scenes.hpp"
#include "grasplab/trials/merge_pairs.hpp"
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

std::string fixed(double v, int digits) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(digits);
  o << v;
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
  // views that merge with nothing else of their label (crowd mislabels)
  // stay out of the stored models and are reported
  learning::SplitModels split = learning::split_outlier_models(std::move(models.value()));
  auto ids = learning::store_models(store, split.kept, run.id(), p.now_ms);
  if (!ids) return fail(ids.error());
  out.model_ids = *ids;
  Json outliers = Json::array();
  for (const ObjectModel& m : split.outliers) {
    outliers.push_back({{"label", m.label}, {"views", m.member_views}});
    out.outlier_views.insert(out.outlier_views.end(), m.member_views.begin(), m.member_views.end());
  }
  Json report;
  report["views"] = out.views;
  report["skipped"] = out.skipped;
  report["models"] = out.model_ids;
  report["outliers"] = outliers;
  report["implausible_merges"] = out.stats.implausible;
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
  if (p.similar_pairs > 100000)
    return make_error("invalid_argument", "similar pairs must be 0 .. 100000", "similar_pairs");
  Json pj = filter_json(p.filter);
  pj["max_pairs"] = p.max_pairs;
  pj["seed"] = p.seed;
  pj["label_from_truth"] = p.label_from_truth;
  pj["similar_pairs"] = p.similar_pairs;
  RunRecord run(store, "propose_merge_pairs", pj, p.now_ms);
  if (!run.ok()) return run.error();
  PairsResult out;
  out.run_id = run.id();
  auto fail = [&](const Error& e) -> Result<PairsResult> {
    run.fail(e);
    return e;
  };
  if (p.label_from_truth) {
    // same-label pairs and pairs of similar objects, labelled from truth
    auto views = load_ground_truth_views(store, p.filter);
    if (!views) return fail(views.error());
    MergePairSetParams mp;
    mp.max_same_label = p.max_pairs;
    mp.max_similar_object = p.similar_pairs;
    mp.seed = p.seed;
    mp.tolerance = p.tolerance;
    PairSetSummary summary;
    auto pairs = label_merge_pairs(*views, mp, &summary, [&](int done, int total) {
      if (progress) progress("register pairs", done, total);
    });
    if (!pairs) return fail(pairs.error());
    for (const TruthPair& tp : *pairs) {
      auto id = learning::store_merge_pair(store, tp.base_view, tp.target_view, tp.metrics,
                                           tp.correct, true, p.now_ms, tp.target_to_base);
      if (!id) return fail(id.error());
      ++out.proposed;
      ++(tp.correct ? out.correct : out.wrong);
    }
    out.similar_object = summary.similar_object;
    out.mislabelled = summary.mislabelled;
    Json report{{"proposed", out.proposed},
                {"correct", out.correct},
                {"wrong", out.wrong},
                {"unlabelled", 0},
                {"similar_object", out.similar_object},
                {"mislabelled", out.mislabelled},
                {"summary", summary.to_string()}};
    if (Status st = run.succeed(report.dump()); !st) return st.error();
    return out;
  }
  auto loaded = learning::load_demonstrations(store, p.filter);
  if (!loaded) return fail(loaded.error());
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
    const std::optional<bool> correct;  // for the researcher's yes/no page
    const View& va = loaded->views[a];
    const View& vb = loaded->views[b];
    auto id = learning::store_merge_pair(store, va.id, vb.id, m, correct, correct.has_value(),
                                         p.now_ms, reg->target_to_base);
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
  std::vector<sim::ObjectSpec> objects = twenty_nine_objects();
  for (const sim::ObjectSpec& o : p.extra_objects) {
    bool dup = false;
    for (const sim::ObjectSpec& b : objects) dup = dup || b.name == o.name;
    if (dup)
      return fail(make_error("invalid_argument",
                             "object '" + o.name + "' is a built-in object's name",
                             "extra_objects"));
    objects.push_back(o);
  }
  SimTesterParams tester_params;
  tester_params.scene.varied_poses = p.varied_poses;
  SimGraspTester tester(objects, tester_params);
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

// One unit of the simulated grasp evaluation (Fig. 14/15/17): an object and
// a grasp source. Run on a worker thread with that thread's own simulator.
struct GraspJob {
  std::string section;                 // "10 objects" (or "set NAME") | "property objects"
  std::string label;                   // the object's label (= the model's label)
  std::string object;                  // simulated object name
  std::string source;                  // "crowd" | "expert" | "geometric"
  const ObjectModel* model = nullptr;  // learned sources only (shared read-only)
  std::uint64_t seed = 0;              // per object, the same for every source
};

TesterStats minus(const TesterStats& a, const TesterStats& b) {
  TesterStats d;
  d.trials = a.trials - b.trials;
  d.placed = a.placed - b.placed;
  d.recognised = a.recognised - b.recognised;
  d.reachable = a.reachable - b.reachable;
  d.succeeded = a.succeeded - b.succeeded;
  d.total_ms = a.total_ms - b.total_ms;
  d.place_ms = a.place_ms - b.place_ms;
  d.segment_ms = a.segment_ms - b.segment_ms;
  d.recognise_ms = a.recognise_ms - b.recognise_ms;
  d.execute_ms = a.execute_ms - b.execute_ms;
  return d;
}

void add_to(TesterStats& a, const TesterStats& b) {
  a.trials += b.trials;
  a.placed += b.placed;
  a.recognised += b.recognised;
  a.reachable += b.reachable;
  a.succeeded += b.succeeded;
  a.total_ms += b.total_ms;
  a.place_ms += b.place_ms;
  a.segment_ms += b.segment_ms;
  a.recognise_ms += b.recognise_ms;
  a.execute_ms += b.execute_ms;
}

// The geometric baseline: candidates planned on the segmented cloud only.
std::vector<Eigen::Isometry3d> plan_on_cloud(const PlacedObject& placed, sim::Environment&) {
  std::vector<Eigen::Isometry3d> out;
  auto grasps = learning::plan_geometric_grasps(placed.cloud);
  if (grasps)
    for (const learning::BaselineGrasp& g : *grasps) out.push_back(g.pose);
  return out;
}

// Learned sources: outlier filter, a seeded subset of at most max_grasps,
// Algorithm 2 with the simulator, then eval_trials fresh poses on which the
// robot uses its database: the high-probability grasps (all surviving ones
// when none is high), best first, the first reachable one executed.
// Geometric: eval_trials fresh poses planned on the segmented cloud.
GraspObjectResult run_grasp_job(SimGraspTester& tester, const GraspJob& job,
                                const EvaluateParams& p) {
  const auto t0 = std::chrono::steady_clock::now();
  const TesterStats before = tester.stats();
  GraspObjectResult r;
  r.section = job.section;
  r.object = job.label;
  r.source = job.source;
  auto tally = [&](const TrialRecord& rec) {
    ++r.eval_trials;
    r.eval_successes += rec.success;
    r.eval_recognised += rec.recognised;
    r.eval_reachable += rec.reachable;
    if (!rec.success) {
      // the reason without numbers, so like failures group together
      std::string why = rec.note.empty() ? "failed" : rec.note;
      if (auto cut = why.find(" (error"); cut != std::string::npos) why.resize(cut);
      ++r.failures[why];
    }
  };
  if (job.source == "geometric") {
    for (int t = 0; t < p.eval_trials; ++t)
      tally(tester.run_planned_trial(job.object, plan_on_cloud,
                                     job.seed * 7777 + 900000 + static_cast<std::uint64_t>(t)));
  } else {
    const ObjectModel& model = *job.model;
    tester.set_object_for_label(model.label, job.object);
    r.grasps = model.grasps.size();
    std::vector<learning::ModelGrasp> kept =
        learning::filter_outlier_grasps(model, model.grasps, learning::kPr2GripperOpening / 2);
    r.outliers = r.grasps - kept.size();
    kept = subset(std::move(kept), p.max_grasps, job.seed);
    r.trained = kept.size();
    if (kept.empty()) {
      r.note = "no grasp inside the model's box";
    } else {
      learning::TrainingParams tp;
      tp.seed = job.seed;
      tp.max_trials = p.max_training_trials;
      auto rep = learning::train_grasps(model, kept, tester, tp);
      if (!rep) {
        r.note = rep.error().to_string();
      } else {
        r.has_learned = true;
        r.high = rep->high_count;
        r.low = rep->low_count;
        r.removed = rep->removed.size();
        r.training_trials = static_cast<int>(rep->trials.size());
        for (const auto& t : rep->trials) r.training_successes += t.success;
        std::vector<learning::ModelGrasp> ranked;
        for (std::size_t i : learning::high_probability(rep->grasps))
          ranked.push_back(rep->grasps[i]);
        if (ranked.empty()) ranked = rep->grasps;
        if (ranked.empty()) r.note = "training removed every grasp";
        for (int t = 0; ranked.size() > 0 && t < p.eval_trials; ++t)
          tally(tester.run_ranked_trial(model, ranked,
                                        job.seed * 7777 + 500000 + static_cast<std::uint64_t>(t)));
        // no surviving grasp: every fresh attempt fails
        if (ranked.empty()) r.eval_trials = p.eval_trials;
      }
    }
  }
  r.stats = minus(tester.stats(), before);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// Runs the jobs on `threads` worker threads. Every job gets a simulator of
// its own (a SimGraspTester made on the worker thread that runs it: one
// Bullet world and OSMesa context for the job's object), because a world's
// sensor noise runs on from render to render: a job's figures then depend
// only on its own seeds, not on the jobs its thread ran before, and are the
// same for any thread count. Results are in job order.
std::vector<GraspObjectResult> run_grasp_jobs(const std::vector<GraspJob>& jobs,
                                              const EvaluateParams& p, const RunProgress& progress,
                                              std::string& error) {
  std::vector<GraspObjectResult> results(jobs.size());
  std::atomic<std::size_t> next{0};
  std::mutex mu;
  int done = 0;
  const int total = static_cast<int>(jobs.size());
  auto worker = [&]() {
    try {
      for (std::size_t i = next++; i < jobs.size(); i = next++) {
        const auto own =
            std::find_if(p.set_objects.begin(), p.set_objects.end(),
                         [&](const sim::ObjectSpec& o) { return o.name == jobs[i].object; });
        auto spec = own != p.set_objects.end() ? Result<sim::ObjectSpec>(*own)
                                               : object_by_name(jobs[i].object);
        if (!spec) throw std::runtime_error(spec.error().to_string());
        SimTesterParams tp = p.tester;
        tp.scene.varied_poses = tp.scene.varied_poses || p.varied_poses;
        SimGraspTester tester({*spec}, tp);
        results[i] = run_grasp_job(tester, jobs[i], p);
        std::lock_guard<std::mutex> lock(mu);
        ++done;
        if (progress) progress("grasp trials", done, total);
      }
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(mu);
      if (error.empty()) error = e.what();
      next = jobs.size();
    }
  };
  const int n = std::max(1, std::min(p.threads, total));
  std::vector<std::thread> pool;
  for (int t = 0; t < n; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  return results;
}

std::string grasp_table(const std::vector<GraspObjectResult>& results, const std::string& section) {
  std::ostringstream o;
  o << "| object | source | success | grasps (outliers) | trained | high / low / removed | "
       "training trials (successes) | failures |\n"
       "|---|---|---|---|---|---|---|---|\n";
  for (const GraspObjectResult& r : results) {
    if (r.section != section) continue;
    o << "| " << r.object << " | " << r.source << " | " << r.eval_successes << "/" << r.eval_trials
      << " (" << pct(r.success()) << ") | ";
    if (r.source == "geometric") {
      o << "– | – | – | – | ";
    } else {
      o << r.grasps << " (" << r.outliers << ") | " << r.trained << " | " << r.high << " / "
        << r.low << " / " << r.removed << " | " << r.training_trials << " (" << r.training_successes
        << ") | ";
    }
    bool first = true;
    for (const auto& [why, n] : r.failures) {
      o << (first ? "" : "; ") << n << "× " << why;
      first = false;
    }
    if (!r.note.empty()) o << (first ? "" : "; ") << r.note;
    o << " |\n";
  }
  return o.str();
}

Result<std::vector<View>> study_views(storage::Store& store, std::optional<std::int64_t> id,
                                      std::vector<learning::TruthView>* truth = nullptr) {
  if (!id) return std::vector<View>{};
  learning::LoadFilter f;
  f.study_id = id;
  auto loaded = learning::load_demonstrations(store, f);
  if (!loaded) return loaded.error();
  if (truth) {
    *truth = loaded->with_truth;
    for (learning::TruthView& t : *truth) t.symmetry = symmetry_of(t.object);
  }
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

struct FreshSet {
  std::string name;
  std::optional<std::int64_t> study;
  std::vector<sim::ObjectSpec> objects;
  std::size_t per_scene;
  std::uint64_t seed_offset;
};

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
  if (p.threads < 1 || p.threads > 16)
    return make_error("invalid_argument", "threads must be 1 .. 16", "threads");
  if (p.fresh_scenes < 0 || p.fresh_scenes > 200)
    return make_error("invalid_argument", "fresh scenes must be 0 .. 200", "fresh_scenes");
  if (p.max_training_trials < 1 || p.max_training_trials > 100000)
    return make_error("invalid_argument", "max training trials must be 1 .. 100000",
                      "max_training_trials");
  // the section of the 10 objects, or of the researcher's set in their place
  const bool own_set = !p.set_objects.empty();
  if (own_set) {
    if (p.set_objects.size() > 64)
      return make_error("invalid_argument", "an object set has at most 64 objects", "set_objects");
    if (p.set_name.empty() || p.set_name.size() > 200)
      return make_error("invalid_argument", "the set's name must be 1 .. 200 characters",
                        "set_name");
    std::set<std::string> names, labels;
    for (const sim::ObjectSpec& o : p.set_objects)
      if (!names.insert(o.name).second || !labels.insert(o.label).second)
        return make_error("invalid_argument",
                          "two objects of the set share the name or label '" + o.name + "'",
                          "set_objects");
  }
  const std::string main_section = own_set ? "set " + p.set_name : "10 objects";
  const std::vector<sim::ObjectSpec> main_objects = own_set ? p.set_objects : ten_objects();
  // a set object by label, else a built-in one
  const auto spec_by_label = [&](const std::string& label) -> Result<sim::ObjectSpec> {
    for (const sim::ObjectSpec& o : main_objects)
      if (o.label == label) return o;
    if (own_set) return make_error("not_found", "no object labelled '" + label + "' in the set");
    return object_by_label(label);
  };
  const auto named_study = [&](std::optional<std::int64_t> given, const std::string& name,
                               bool builtin_only) -> std::optional<std::int64_t> {
    if (given || !builtin_only || !own_set) return study_or(store, given, name);
    return std::nullopt;  // the built-in sections run on a set only when asked for
  };
  const auto crowd = named_study(p.crowd_study, "simulated crowd (" + main_section + ")", false);
  const auto expert = named_study(p.expert_study, "simulated expert (" + main_section + ")", false);
  const auto holdout = named_study(p.holdout_study, "simulated crowd (29 objects)", true);
  const auto pcrowd = named_study(p.property_crowd_study, "simulated crowd (properties)", true);
  const auto pexpert = named_study(p.property_expert_study, "simulated expert (properties)", true);
  Json pj{{"out", p.out_dir},
          {"seed", p.seed},
          {"folds", p.folds},
          {"max_pairs", p.max_pairs},
          {"max_similar_pairs", p.max_similar_pairs},
          {"iterations", p.iterations},
          {"max_grasps", p.max_grasps},
          {"eval_trials", p.eval_trials},
          {"max_training_trials", p.max_training_trials},
          {"threads", p.threads},
          {"settle_seconds", p.tester.scene.settle_seconds},
          {"hold_seconds", p.tester.hold_seconds},
          {"cloud_stride", p.tester.scene.cloud_stride},
          {"grasps", p.grasps},
          {"fresh_scenes", p.fresh_scenes},
          {"seed_set", to_string(p.seed_set)},
          {"every_set_object", p.every_set_object},
          {"varied_poses", p.varied_poses}};
  if (own_set) {
    Json names = Json::array();
    for (const sim::ObjectSpec& o : p.set_objects) names.push_back(o.name);
    pj["object_set"] = p.set_name;
    pj["set_objects"] = names;
  }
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
  rd.title = own_set
                 ? "grasplab learning evaluation on object set " + p.set_name + " (simulated data)"
                 : "grasplab learning evaluation (simulated data)";
  const auto t_start = std::chrono::steady_clock::now();

  std::vector<learning::TruthView> crowd_truth;
  auto crowd_views = study_views(store, crowd, &crowd_truth);
  if (!crowd_views) return fail(crowd_views.error());
  rd.notes.push_back({"recognition data", crowd ? std::to_string(crowd_views->size()) +
                                                      " crowd demonstrations (study " +
                                                      std::to_string(*crowd) + ")"
                                          : own_set ? "none: run 'grasplab learn generate "
                                                      "--object-set " +
                                                          p.set_name + " --profile crowd'"
                                                    : "none: run 'grasplab learn generate "
                                                      "--objects 10 --profile crowd'"});

  // merge classifier from simulation-labelled pairs (cross-validated):
  // same-label pairs (correct or failed registrations, mislabels) and
  // pairs of different but similar objects (always wrong merges)
  learning::MergeDecision decide = learning::threshold_decision();
  std::optional<learning::MergeClassifier> classifier;
  const learning::BuildParams bp;
  if (crowd_truth.size() >= 4) {
    learning::LoadFilter f;
    f.study_id = crowd;
    auto gt_views = load_ground_truth_views(store, f, main_objects);
    if (!gt_views) return fail(gt_views.error());
    MergePairSetParams mp;
    mp.max_same_label = p.max_pairs;
    mp.max_similar_object = p.max_similar_pairs;
    mp.seed = p.seed;
    mp.threads = p.threads;
    mp.build = bp;
    PairSetSummary summary;
    auto pairs = label_merge_pairs(*gt_views, mp, &summary, [&](int done, int total) {
      if (progress) progress("merge pairs (ground truth)", done, total);
    });
    if (!pairs) return fail(pairs.error());
    std::vector<learning::MergeMetrics> m;
    std::vector<bool> c;
    for (const TruthPair& tp : *pairs) {
      m.push_back(tp.metrics);
      c.push_back(tp.correct);
    }
    const auto pos = static_cast<std::size_t>(std::count(c.begin(), c.end(), true));
    rd.notes.push_back({"merge pairs", summary.to_string()});
    const PairPoseSummary pose = summarise_pair_poses(*pairs, *gt_views, mp.tolerance);
    out.pair_poses = pose;
    rd.lead_sections.push_back(
        {"Pairwise registration: right poses (strict truth test)", pair_pose_table(pose)});
    out.headline.push_back({"merge pairs with the right pose (strict, same object)",
                            pct(pose.right_share()) + " of " + std::to_string(pose.pairs)});
    rd.notes.push_back(
        {"merge pair labels",
         "correct = same object and the object pose the registration implies within " +
             fixed(mp.tolerance.max_translation * 100, 1) + " cm (at the target centroid) and " +
             fixed(mp.tolerance.max_rotation * 180 / M_PI, 0) +
             " degrees of the truth, up to the object's declared shape-and-colour symmetry "
             "only (no on-surface fallback)"});
    if (pos >= 2 && m.size() - pos >= 2) {
      const int folds = std::min<int>(p.folds, static_cast<int>(std::min(pos, m.size() - pos)));
      auto sel = learning::select_merge_classifier(m, c, folds, p.seed);
      if (!sel) return fail(sel.error());
      classifier = std::move(sel.value());
      decide = learning::tree_decision(*classifier);
      out.headline.push_back({"merge pairs (correct / wrong)",
                              std::to_string(pos) + " / " + std::to_string(m.size() - pos)});
      out.headline.push_back({"merge tree accuracy (" + std::to_string(folds) + "-fold CV)",
                              pct(classifier->cv.accuracy())});
      out.headline.push_back(
          {"merge tree false positive rate (CV)", pct(classifier->cv.false_positive_rate())});
      out.merge_pairs = summary;
      out.merge_cv = classifier->cv;
    } else {
      rd.notes.push_back({"merge tree", "not trained: fewer than 2 pairs of one kind"});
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
    out.headline.push_back({"recognition, " + main_section + " (sub-sampling)",
                            pct(sub->mean) + " ± " + pct(sub->sd)});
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
  } else if (!own_set) {
    rd.notes.push_back({"holdout data", "none: run 'grasplab learn generate --objects 29'"});
  }
  rd.holdout = hold ? &*hold : nullptr;

  // the headline recognition figures: fresh scenes the models never saw
  for (const FreshSet& fs : {FreshSet{main_section, crowd, main_objects, 10, 900'000},
                             FreshSet{"29 objects", holdout, twenty_nine_objects(), 9, 950'000}}) {
    if (!fs.study || p.fresh_scenes <= 0) continue;
    std::vector<learning::TruthView> truth;
    auto views = study_views(store, fs.study, &truth);
    if (!views) return fail(views.error());
    if (views->size() < 2) continue;
    if (progress) progress("fresh scenes (" + std::string(fs.name) + ")", 0, 1);
    learning::BuildParams b;
    b.seed = p.seed;
    auto built = learning::build_models(*views, decide, b);
    if (!built) return fail(built.error());
    learning::SplitModels split = learning::split_outlier_models(std::move(built.value()));
    learning::Recognizer rec(lab_recognition_params());
    for (const ObjectModel& m : split.kept)
      if (Status st = rec.add_model(m); !st) return fail(st.error());
    FreshSceneParams fp;
    fp.objects = fs.objects;
    fp.scenes = p.fresh_scenes;
    fp.per_scene = fs.per_scene;
    fp.seed = seed_base(p.seed_set) + fs.seed_offset + p.seed;
    fp.varied_poses = p.varied_poses;
    auto r = evaluate_fresh_scenes(rec, model_truth(split.kept, truth), fp);
    if (!r) return fail(r.error());
    if (progress) progress("fresh scenes (" + std::string(fs.name) + ")", 1, 1);
    std::vector<double> q = r->query_ms;
    std::sort(q.begin(), q.end());
    const auto at = [&](double f) {
      return q.empty() ? 0.0 : q[std::min(q.size() - 1, static_cast<std::size_t>(f * q.size()))];
    };
    std::ostringstream body;
    body << "Models from the study's " << views->size() << " demonstrations (" << split.kept.size()
         << " models; " << split.outliers.size()
         << " outlier models of views that merged with nothing else of their label kept out); "
         << "queries: every cluster of at least " << fp.min_cluster_points
         << " points of the live segmentation of " << r->scenes << " new scenes (" << fp.per_scene
         << " objects on the table, " << to_string(p.seed_set) << " seeds from " << fp.seed
         << "). Label: the recognised label is the cluster's "
         << "object's. Pose: the object pose the recognition implies is within "
         << fixed(fp.tolerance.max_translation * 100, 1) << " cm (at the cluster centroid) and "
         << fixed(fp.tolerance.max_rotation * 180 / M_PI, 0)
         << "° of the truth, up to the object's declared symmetry. Query time (CPU of the "
            "recognising thread): median "
         << fixed(at(0.5), 1) << " ms, p95 " << fixed(at(0.95), 1) << " ms at " << rec.size()
         << " models.\n\n"
         << fresh_scene_table(*r);
    rd.lead_sections.push_back(
        {"Recognition on fresh scenes (" + std::string(fs.name) + ")", body.str()});
    out.headline.push_back({"recognition on fresh scenes, " + std::string(fs.name) + " (label)",
                            pct(r->label_accuracy()) + " of " + std::to_string(r->clusters)});
    out.headline.push_back({"recognition on fresh scenes, " + std::string(fs.name) + " (pose)",
                            pct(r->pose_accuracy())});
    out.fresh[fs.name] = *r;
  }

  // grasps: crowd vs expert vs the geometric baseline, on worker threads
  std::vector<GraspObjectResult> grasp_results;
  if (p.grasps) {
    const auto t_grasps = std::chrono::steady_clock::now();
    // models per section and source, built here (the jobs share them read-only)
    std::vector<std::unique_ptr<ObjectModel>> model_store;
    std::vector<GraspJob> learned_jobs, geometric_jobs;
    struct Section {
      std::string name;
      std::optional<std::int64_t> crowd, expert;
    };
    int object_index = 0;
    // objects of a section without a learned row, and why (for the caption)
    std::map<std::string, std::vector<std::string>> missing_learned;
    for (const Section& sec :
         {Section{main_section, crowd, expert}, Section{"property objects", pcrowd, pexpert}}) {
      if (progress) progress("grasp models (" + std::string(sec.name) + ")", 0, 1);
      std::map<std::string, std::map<std::string, ObjectModel>> models;  // source -> label -> model
      std::set<std::string> labels;
      using Named = std::pair<const char*, std::optional<std::int64_t>>;
      for (const Named& nv : {Named{"crowd", sec.crowd}, Named{"expert", sec.expert}}) {
        auto v = study_views(store, nv.second);
        if (!v) return fail(v.error());
        if (v->empty()) continue;
        for (const View& view : *v)
          if (sec.name == main_section ? spec_by_label(view.label).ok()
                                       : object_by_label(view.label).ok())
            labels.insert(view.label);
        learning::BuildParams b;
        b.seed = p.seed;
        auto built = learning::build_models(*v, decide, b);
        if (!built) return fail(built.error());
        models[nv.first] = largest_per_label(std::move(built.value()));
      }
      if (progress) progress("grasp models (" + std::string(sec.name) + ")", 1, 1);
      if (models.empty()) continue;
      // every object of the section's set has a row, also one no
      // demonstration shows (the geometric planner still tries it)
      if (p.every_set_object) {
        const std::vector<sim::ObjectSpec> set =
            sec.name == main_section ? main_objects : property_objects();
        for (const sim::ObjectSpec& o : set) labels.insert(o.label);
      }
      for (const std::string& label : labels) {
        auto spec = sec.name == main_section ? spec_by_label(label) : object_by_label(label);
        std::vector<std::string> without;
        for (const auto& [source, per_label] : models)
          if (!per_label.count(label)) without.push_back(source);
        if (without.empty()) continue;
        std::string note = label + ": no " + without[0];
        for (std::size_t k = 1; k < without.size(); ++k) note += " or " + without[k];
        note += " model (no demonstration of it recorded: only successful pickups are)";
        if (auto why = why_gripper_cannot_hold(*spec)) note += "; the reason: the " + *why;
        missing_learned[sec.name].push_back(note);
      }
      for (const std::string& label : labels) {
        auto spec = sec.name == main_section ? spec_by_label(label) : object_by_label(label);
        GraspJob base;
        base.section = sec.name;
        base.label = label;
        base.object = spec->name;
        base.seed = p.seed * 131 + static_cast<std::uint64_t>(object_index++);
        for (const char* source : {"crowd", "expert"}) {
          auto sit = models.find(source);
          if (sit == models.end()) continue;
          auto it = sit->second.find(label);
          GraspJob j = base;
          j.source = source;
          if (it == sit->second.end()) continue;  // no model of this object from this source
          model_store.push_back(std::make_unique<ObjectModel>(it->second));
          j.model = model_store.back().get();
          learned_jobs.push_back(j);
        }
        GraspJob g = base;
        g.source = "geometric";
        geometric_jobs.push_back(g);
      }
    }
    // the longest jobs (training + evaluation) first, so the threads finish together
    std::vector<GraspJob> jobs = learned_jobs;
    jobs.insert(jobs.end(), geometric_jobs.begin(), geometric_jobs.end());
    std::string worker_error;
    grasp_results = run_grasp_jobs(jobs, p, progress, worker_error);
    if (!worker_error.empty())
      return fail(make_error("internal", "grasp trial worker: " + worker_error, "grasps"));
    // back into the order of the report: section, object, source
    std::stable_sort(grasp_results.begin(), grasp_results.end(),
                     [](const GraspObjectResult& a, const GraspObjectResult& b) {
                       return std::tie(a.section, a.object) < std::tie(b.section, b.object);
                     });
    std::map<std::string, std::vector<learning::GraspSuccessRow>> success_rows, high_rows;
    for (const GraspObjectResult& r : grasp_results) {
      auto& rows = success_rows[r.section];
      if (rows.empty() || rows.back().object != r.object) rows.push_back({r.object, {}});
      rows.back().success[r.source] = r.success();
      if (r.source == "geometric" || !r.has_learned) continue;
      auto& hrows = high_rows[r.section];
      if (hrows.empty() || hrows.back().object != r.object) hrows.push_back({r.object, {}});
      hrows.back().success[r.source] = r.high_ratio();
    }
    rd.grasp_success = success_rows[main_section];
    const std::vector<learning::GraspSuccessRow>& high = high_rows[main_section];
    const std::vector<learning::GraspSuccessRow>& prop_success = success_rows["property objects"];
    rd.grasp_success_text =
        "Fig. 14: grasp success per object on " + std::to_string(p.eval_trials) +
        " fresh simulated trials per object and source (the object at a new random pose, "
        "head-camera segmentation, recognition, the grasp moved into the scene, reach, approach, "
        "close, lift 15 cm, hold " +
        fixed(p.tester.hold_seconds, 1) +
        " s). Learned sources: models built from the crowd or the expert demonstrations, at most " +
        std::to_string(p.max_grasps) +
        " grasps per model trained by Algorithm 2 (epsilon 1, x0.975, N = 3, at most " +
        std::to_string(p.max_training_trials) +
        " trials), then the high-probability grasps best first, the first reachable one "
        "executed. Geometric: the baseline planner on the segmented cloud only. The same " +
        std::to_string(p.eval_trials) + " poses per object for every source.";
    for (const std::string& note : missing_learned[main_section])
      rd.grasp_success_text += " Not learned: " + note + ".";
    if (!high.empty())
      rd.bar_sections.push_back(
          {"High-probability grasps (Fig. 15)",
           "Share of each model's trained grasps (after the outlier filter and the subset of at "
           "most " +
               std::to_string(p.max_grasps) +
               ") whose success probability after training is above 0.5.",
           "high_probability.svg", high});
    if (!prop_success.empty())
      rd.bar_sections.push_back(
          {"Objects with non-visual properties (Fig. 17)",
           "Grasp success where what matters cannot be seen: the slippery bottle body (grippable "
           "neck), the hammer's heavy head (off-centre mass), the toy's detachable hat, the "
           "flower's fragile blossom and the truck's free wheels. Learned grasps come from the "
           "demonstrations; the geometric planner sees only the cloud. Same procedure and trial "
           "counts as Fig. 14." +
               [&] {
                 std::string t;
                 for (const std::string& n : missing_learned["property objects"])
                   t += " Not learned: " + n + ".";
                 return t;
               }(),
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
      if (n > 0)
        out.headline.push_back({std::string("objects with >= 80 % success, ") + k,
                                std::to_string(over) + " of " + std::to_string(n)});
    }
    for (const char* k : {"crowd", "expert"}) {
      const double m = mean_of(high, k);
      if (m >= 0)
        out.headline.push_back(
            {std::string("high-probability grasp ratio, ") + k + " (mean)", pct(m)});
    }
    for (const char* k : {"crowd", "expert", "geometric"}) {
      const double m = mean_of(prop_success, k);
      if (m >= 0)
        out.headline.push_back({std::string("property objects, ") + k + " (mean)", pct(m)});
    }
    TesterStats ts;
    for (const GraspObjectResult& r : grasp_results) add_to(ts, r.stats);
    out.grasp_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_grasps).count();
    if (ts.trials > 0) {
      out.headline.push_back({"simulated grasp trials", std::to_string(ts.trials)});
      std::ostringstream ms;
      ms.setf(std::ios::fixed);
      ms.precision(0);
      ms << ts.mean_ms() << " ms (place " << ts.place_ms / ts.trials << ", segment "
         << ts.segment_ms / ts.trials << ", recognise " << ts.recognise_ms / ts.trials
         << ", execute " << ts.execute_ms / ts.trials << ")";
      out.headline.push_back({"ms per trial (one thread)", ms.str()});
      out.headline.push_back(
          {"trials recognised", pct(static_cast<double>(ts.recognised) / ts.trials)});
      out.headline.push_back(
          {"grasp section wall time",
           fixed(out.grasp_seconds, 1) + " s on " + std::to_string(p.threads) + " threads"});
    }
    out.grasps = grasp_results;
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
  if (!grasp_results.empty()) {
    // the numbers behind Fig. 14/15/17, next to the paper's
    std::ostringstream o;
    o << "\n## Grasp trials in numbers\n\n"
      << "Per object and source: successes on the fresh evaluation trials; for learned "
         "sources the model's grasps (outliers removed by the bounding-box filter), the "
         "subset trained, the split after Algorithm 2 and the training trials. Paper (Kent et "
         "al. 2016, Fig. 14): at least 80 % success for most objects with grasps learned from "
         "crowd and from expert data; exceptions the black cup (segmentation failed, all three "
         "systems), the truck (crowd model incomplete) and the bone (crowd: few "
         "high-probability grasps). Fig. 15: the expert ratio of high-probability grasps "
         "clearly above the crowd's. Fig. 17: learned grasps beat the geometric planner on "
         "every supplemental object (100 % for the bottle).\n\n"
      << "### " << (own_set ? "Object set " + p.set_name : std::string("10 objects"))
      << " (Fig. 14, 15)\n\n"
      << grasp_table(grasp_results, main_section) << "\n### Property objects (Fig. 17)\n\n"
      << grasp_table(grasp_results, "property objects") << "\n"
      << "Trials: " << p.eval_trials << " evaluation trials per object and source, training "
      << "at most " << p.max_grasps << " grasps x N = 3 (at most " << p.max_training_trials
      << " trials per model); " << p.threads << " worker threads, " << fixed(out.grasp_seconds, 1)
      << " s wall time for the grasp trials.\n";
    std::ofstream f(p.out_dir + "/report.md", std::ios::app);
    f << o.str();
    if (!f)
      return fail(make_error("io_error", "cannot append to " + p.out_dir + "/report.md", "out"));
    out.report_markdown += o.str();
  }
  if (Status st = run.succeed(out.report_markdown); !st) return st.error();
  return out;
}

}  // namespace grasplab::trials
