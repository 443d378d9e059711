// bench_fresh_scenes: recognition of objects in FRESH cluttered scenes
// (trials/fresh_scenes.hpp), label and pose, for the ten objects or the 29.
//
// Training views: each object alone on the table at fresh random poses
// (trials::TrialScenes, the views the demonstration generator records);
// merge pairs among them labelled by the strict truth test train the C4.5
// merge tree, which builds the models per label (Algorithm 1). Queries: the
// clusters of the live segmentation of new scenes (several objects on the
// table at once, seeds the models never saw). Printed: the per-object table,
// label and pose accuracy, and the wall time per query (median and p95).
//
// usage: bench_fresh_scenes [--views N] [--scenes N] [--set ten|29|files]
//                           [--object-file F.json]...  (real meshes: with --set files
//                           or alone only those, else added to the set)
//                           [--seeds tuning|held-out] [--no-physical-checks]
//                           [--no-fine] [--no-half-turns] [--icp-tolerance X]
//                           [--icp-iterations N] [--icp-max-points N]
//                           [--fine-max-points N]   (0 = every point)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "bench_objects.hpp"
#include "grasplab/learning/decision_tree.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/trials/evaluation_seeds.hpp"
#include "grasplab/trials/fresh_scenes.hpp"
#include "grasplab/trials/merge_pairs.hpp"
#include "grasplab/trials/object_sets.hpp"
#include "grasplab/trials/trial_scene.hpp"

using namespace grasplab;

namespace {

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  int views = 6, scenes = 6;
  std::string set = "ten";
  bool set_given = false;
  std::vector<std::string> files;  // --object-file
  trials::SeedSet seeds = trials::SeedSet::kTuning;
  learning::RecognitionParams rp = trials::lab_recognition_params();
  for (int i = 1; i < argc; ++i) {
    const bool has = i + 1 < argc;
    if (!std::strcmp(argv[i], "--no-physical-checks")) {
      rp.reject_implausible = false;
    } else if (!std::strcmp(argv[i], "--icp-tolerance") && has) {
      rp.registration.icp_tolerance = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--icp-iterations") && has) {
      rp.registration.icp_iterations = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--icp-max-points") && has) {
      rp.registration.icp_max_points = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--fine-max-points") && has) {
      rp.registration.fine_icp_max_points = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--no-fine")) {
      rp.registration.fine_icp_iterations = 0;
    } else if (!std::strcmp(argv[i], "--no-half-turns")) {
      rp.registration.test_half_turns = false;
    } else if (!std::strcmp(argv[i], "--views") && has) {
      views = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--scenes") && has) {
      scenes = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--set") && has) {
      set = argv[++i];
      set_given = true;
    } else if (!std::strcmp(argv[i], "--object-file") && has) {
      files.push_back(argv[++i]);
      if (set == "ten" && !set_given) set = "files";
    } else if (!std::strcmp(argv[i], "--seeds") && has) {
      auto s = trials::seed_set_from_string(argv[++i]);
      if (!s) {
        std::fprintf(stderr, "--seeds must be tuning or held-out\n");
        return 2;
      }
      seeds = *s;
    } else {
      std::fprintf(stderr,
                   "usage: bench_fresh_scenes [--views N] [--scenes N] [--set ten|29|files] "
                   "[--object-file F.json]... "
                   "[--seeds tuning|held-out] [--no-physical-checks] [--no-fine] "
                   "[--no-half-turns] [--icp-tolerance X] [--icp-iterations N] "
                   "[--icp-max-points N] [--fine-max-points N]\n");
      return 2;
    }
  }
  if (views < 2 || views > 40 || scenes < 1 || scenes > 100) {
    std::fprintf(stderr, "--views 2 .. 40, --scenes 1 .. 100\n");
    return 2;
  }
  std::vector<sim::ObjectSpec> objects;
  if (!bench::bench_objects(set, files, objects)) return 2;
  const std::uint64_t base = trials::seed_base(seeds);
  std::printf(
      "== fresh-scene recognition: %zu objects, %d training views each, %d scenes, %s "
      "seeds\n",
      objects.size(), views, scenes, to_string(seeds));
  auto t0 = std::chrono::steady_clock::now();

  // training views with their truth
  trials::TrialScenes placements(objects);
  std::vector<learning::TruthView> truth;
  std::int64_t id = 1;
  for (std::size_t oi = 0; oi < objects.size(); ++oi) {
    int got = 0;
    for (int k = 0; k < 3 * views && got < views; ++k) {
      auto placed =
          placements.place(objects[oi].name, base + 100'000 + oi * 1000 + static_cast<unsigned>(k));
      if (!placed) continue;
      learning::TruthView v;
      v.view.id = id++;
      v.view.label = objects[oi].label;
      v.view.cloud = placed->cloud;
      v.object_to_base = placed->object_to_base;
      v.object = objects[oi].name;
      v.symmetry = objects[oi].symmetry;
      truth.push_back(std::move(v));
      ++got;
    }
  }
  std::printf("training views: %zu (%.1f s)\n", truth.size(), seconds_since(t0));

  // the merge tree from strictly labelled pairs, then the models
  t0 = std::chrono::steady_clock::now();
  trials::MergePairSetParams mp;
  mp.max_same_label = 400;
  mp.max_similar_object = 200;
  trials::PairSetSummary summary;
  auto pairs = trials::label_merge_pairs(truth, mp, &summary);
  if (!pairs) {
    std::fprintf(stderr, "pairs: %s\n", pairs.error().to_string().c_str());
    return 1;
  }
  std::vector<learning::MergeMetrics> m;
  std::vector<bool> c;
  for (const trials::TruthPair& tp : *pairs) {
    m.push_back(tp.metrics);
    c.push_back(tp.correct);
  }
  learning::MergeDecision decide = learning::threshold_decision();
  std::string decision = "threshold rule";
  auto tree = learning::select_merge_classifier(m, c, 10, 1);
  if (tree) {
    decide = learning::tree_decision(*tree);
    decision = "C4.5 tree (CV accuracy " + std::to_string(tree->cv.accuracy()) + ", FPR " +
               std::to_string(tree->cv.false_positive_rate()) + ")";
  }
  std::printf("merge pairs: %s\nmerge decision: %s\n", summary.to_string().c_str(),
              decision.c_str());
  std::vector<learning::View> plain;
  for (const learning::TruthView& v : truth) plain.push_back(v.view);
  learning::BuildStats st;
  auto models = learning::build_models(plain, decide, {}, &st);
  if (!models) {
    std::fprintf(stderr, "models: %s\n", models.error().to_string().c_str());
    return 1;
  }
  learning::SplitModels split = learning::split_outlier_models(std::move(models.value()));
  learning::Recognizer rec(rp);
  for (const learning::ObjectModel& om : split.kept)
    if (auto s = rec.add_model(om); !s) {
      std::fprintf(stderr, "model: %s\n", s.error().to_string().c_str());
      return 1;
    }
  std::printf(
      "models: %zu from %zu views, %zu outlier models kept out (%d merges, %d refused "
      "as impossible; %.1f s)\n",
      split.kept.size(), plain.size(), split.outliers.size(), st.merges, st.implausible,
      seconds_since(t0));

  // fresh scenes
  t0 = std::chrono::steady_clock::now();
  trials::FreshSceneParams fp;
  fp.objects = objects;
  fp.scenes = scenes;
  fp.per_scene = std::min<std::size_t>(set == "29" ? 9 : 10, objects.size());
  fp.seed = base + 900'000;
  auto r = trials::evaluate_fresh_scenes(rec, trials::model_truth(split.kept, truth), fp);
  if (!r) {
    std::fprintf(stderr, "fresh scenes: %s\n", r.error().to_string().c_str());
    return 1;
  }
  std::printf("\n%s\n", trials::fresh_scene_table(*r).c_str());
  std::printf("label accuracy: %d / %d = %.1f %% (target: %s)\n", r->right_label, r->clusters,
              100 * r->label_accuracy(), set == "29" ? ">= 90 %" : ">= 95 %");
  std::printf("pose accuracy (right label and pose): %d / %d = %.1f %%\n", r->right_pose,
              r->clusters, 100 * r->pose_accuracy());
  std::printf("candidates refused as physically impossible: %d\n", r->implausible);
  std::printf(
      "query ms (thread CPU) at %zu models: median %.1f, p95 %.1f, max %.1f (target median <= 20, "
      "p95 <= 100 at 30 models)\n",
      rec.size(), quantile(r->query_ms, 0.5), quantile(r->query_ms, 0.95),
      quantile(r->query_ms, 1.0));
  {
    // where the time goes: queries that needed the 6-DOF pass against the rest
    std::vector<double> four, six;
    double regs = 0;
    for (std::size_t k = 0; k < r->query_ms.size(); ++k) {
      (r->query_six_dof[k] ? six : four).push_back(r->query_ms[k]);
      regs += r->query_registrations[k];
    }
    std::printf(
        "queries settled by the 4-DOF pass: %zu (median %.1f, p95 %.1f ms); needing the 6-DOF "
        "pass: %zu (median %.1f, p95 %.1f ms); registrations per query: %.2f\n",
        four.size(), quantile(four, 0.5), quantile(four, 0.95), six.size(), quantile(six, 0.5),
        quantile(six, 0.95), r->query_ms.empty() ? 0.0 : regs / r->query_ms.size());
  }
  std::printf("scenes: %d in %.1f s\n", r->scenes, seconds_since(t0));
  return 0;
}
