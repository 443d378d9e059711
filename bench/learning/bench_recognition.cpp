// bench_recognition: figures for issue #7 "recognition" (printed, never
// pass/fail).
//   1. ms per query at 10, 30 and 100 models (median, p95), registrations
//      per query and the stage split, on synthetic Kinect-like views
//      (2 mm point spacing on the object, 1.5 mm noise; ~1 000 points per
//      query after the 6 mm voxel grid for the larger objects);
//   2. with --db FILE (a database of `grasplab learn generate`): the same on
//      the simulator's head-camera views, then recognition accuracy by
//      repeated random sub-sampling (5 iterations, mean ± sd) on the
//      10-object study and holdout with swap on the 29-object study, with
//      the confusion pairs. The merge decision is trained like `grasplab
//      learn evaluate` does (ground-truth labelled pairs, C4.5 selection).
// usage: bench_recognition [--db FILE] [--queries N] [--no-timing] [--no-accuracy]
//                          [--no-synthetic] [--study10 NAME] [--study29 NAME] [--max-pairs N]
//                          [--diagnose LABEL] [--old-path]
// --old-path also times the previous recognition path (see old_path()) in
// the same run, so before/after share the machine's load.
#include <sys/sysinfo.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/decision_tree.hpp"
#include "grasplab/learning/evaluation.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/recognition.hpp"
#include "grasplab/learning/synthetic.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/object_sets.hpp"

#include "bench_util.hpp"

using namespace grasplab;
using namespace grasplab::learning;
using bench::Clock;
using bench::ms;
using bench::quantile;

namespace {

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}
void print_load() {
  double l[3] = {0, 0, 0};
  if (getloadavg(l, 3) == 3)
    std::printf("load average: %.2f %.2f %.2f (%d cores)\n", l[0], l[1], l[2], get_nprocs());
}

// A query set and a model database of exactly `count` models.
struct Database {
  std::vector<ObjectModel> models;
  std::vector<std::pair<std::string, PointCloud>> queries;
};

// The previous path (PCL's FPFH estimator, every candidate registered, every
// refined hypothesis to the end of ICP, no colour yaw sweep) for before/after
// figures.
RecognitionParams old_path() {
  RecognitionParams p;
  p.prepare.pcl_fpfh = true;
  p.yaw_sweep = false;
  p.accept_error = 0;
  p.registration.icp_coarse_iterations = 0;
  p.registration.colour_yaw_sweep = false;
  return p;
}

void time_queries(const char* title, const std::vector<Database>& dbs,
                  const RecognitionParams& params = {}) {
  std::printf("== %s\n", title);
  std::printf("%7s %10s %10s %10s %11s %8s %10s %10s %9s\n", "models", "median ms", "p95 ms",
              "mean ms", "prepare ms", "regs", "points q", "points m", "accuracy");
  for (const Database& db : dbs) {
    Recognizer rec(params);
    double model_points = 0;
    for (ObjectModel m : db.models) {
      if (!rec.add_model(std::move(m))) continue;
      model_points += static_cast<double>(rec.model(rec.size() - 1).prepared.size());
    }
    std::vector<double> total, prep, regs, pts;
    // stage sums (ms) over the queries
    double s_filter = 0, s_normals = 0, s_desc = 0, s_attr = 0, s_match = 0, s_ransac = 0,
           s_icp = 0, s_metrics = 0;
    int right = 0;
    for (const auto& [label, cloud] : db.queries) {
      const auto t0 = Clock::now();
      auto q = prepare_cloud(cloud, rec.params().prepare);
      const auto t1 = Clock::now();
      if (!q) continue;
      auto r = rec.recognise(*q);
      const auto t2 = Clock::now();
      if (!r) continue;
      total.push_back(ms(t0, t2));
      prep.push_back(ms(t0, t1));
      regs.push_back(static_cast<double>(r->registrations));
      pts.push_back(static_cast<double>(q->size()));
      if (r->label == label) ++right;
      const PrepareTimes pt = q->times();
      s_filter += pt.filter;
      s_normals += pt.normals;
      s_desc += pt.descriptors;
      s_attr += pt.attributes;
      s_match += r->ms_matching;
      s_ransac += r->ms_ransac;
      s_icp += r->ms_icp;
      s_metrics += r->ms_metrics;
    }
    std::printf("%7zu %10.1f %10.1f %10.1f %11.1f %8.1f %10.0f %10.0f %8.1f%%\n", rec.size(),
                quantile(total, 0.5), quantile(total, 0.95), mean(total), mean(prep), mean(regs),
                quantile(pts, 0.5), model_points / std::max<std::size_t>(1, rec.size()),
                100.0 * right / std::max<std::size_t>(1, total.size()));
    const double nq = static_cast<double>(std::max<std::size_t>(1, total.size()));
    std::printf(
        "        mean ms per query: filter %.1f, normals %.1f, descriptors %.1f, attributes %.1f"
        " | matching %.1f, ransac %.1f, icp %.1f, metrics %.1f\n",
        s_filter / nq, s_normals / nq, s_desc / nq, s_attr / nq, s_match / nq, s_ransac / nq,
        s_icp / nq, s_metrics / nq);
  }
  print_load();
  std::printf("(target <= 100 ms per query at 30 models; regs = registrations per query)\n\n");
}

// Synthetic: `count` objects (defaults + recoloured/resized variants), one
// model per object from 6 views around it, 40 fresh queries.
Database synthetic_database(std::size_t count, std::mt19937_64& rng) {
  Database db;
  ViewParams vp;
  vp.spacing = 0.002;
  vp.noise_sd = 0.0015;
  const auto set = object_set(count, 11);
  std::int64_t id = 1;
  for (const auto& o : set) {
    std::vector<View> views;
    for (int k = 0; k < 6; ++k) {
      Eigen::Isometry3d p = random_table_pose(o, vp, rng);
      p.linear() = Eigen::AngleAxisd(1.05 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      View v;
      v.id = id++;
      v.label = o.name;
      v.cloud = render_view(o, p, vp, rng).cloud;
      views.push_back(std::move(v));
    }
    auto models = build_models(views, threshold_decision());
    if (!models || models->empty()) continue;
    // the largest component stands for the object: exactly one model each
    auto best = std::max_element(models->begin(), models->end(), [](const auto& a, const auto& b) {
      return a.member_views.size() < b.member_views.size();
    });
    best->id = static_cast<std::int64_t>(db.models.size()) + 1;
    db.models.push_back(std::move(*best));
  }
  for (int q = 0; q < 40; ++q) {
    const auto& o = set[static_cast<std::size_t>(q) % set.size()];
    db.queries.emplace_back(o.name, random_view(o, vp, rng).cloud);
  }
  return db;
}

struct Args {
  std::string db;
  std::string study10 = "simulated crowd (10 objects)";
  std::string study29 = "simulated crowd (29 objects)";
  bool timing = true, accuracy = true, synthetic = true;
  bool old_path = false;  // also time the previous path (before/after in one run)
  std::size_t max_pairs = 300;
  std::string diagnose;  // a label: per test view of it, every model's registration and error
};

Result<std::vector<TruthView>> study_views(storage::Store& store, const std::string& name) {
  auto studies = store.studies().list_studies();
  if (!studies) return studies.error();
  for (const auto& s : *studies)
    if (s.name == name) {
      LoadFilter f;
      f.study_id = s.id;
      auto d = load_demonstrations(store, f);
      if (!d) return d.error();
      // the simulated objects' declared symmetries for the strict truth test
      for (TruthView& t : d->with_truth) t.symmetry = trials::symmetry_of(t.object);
      return d->with_truth;
    }
  return make_error("not_found", "no study named '" + name + "'", "study");
}

// Views of labels seen at least twice (a label needs a train and a test view).
std::vector<View> plain(const std::vector<TruthView>& tv) {
  std::map<std::string, int> count;
  for (const auto& t : tv) ++count[t.view.label];
  std::vector<View> v;
  for (const auto& t : tv)
    if (count[t.view.label] >= 2) v.push_back(t.view);
  return v;
}

void print_confusions(const ConfusionMatrix& cm) {
  std::map<std::pair<std::string, std::string>, int> wrong;
  for (std::size_t i = 0; i < cm.labels.size(); ++i)
    for (std::size_t j = 0; j <= cm.labels.size(); ++j)
      if (i != j && cm.counts[i][j] > 0)
        wrong[{cm.labels[i], j < cm.labels.size() ? cm.labels[j] : "unknown"}] += cm.counts[i][j];
  std::vector<std::pair<int, std::string>> sorted;
  for (const auto& [k, n] : wrong) sorted.emplace_back(n, k.first + " -> " + k.second);
  std::sort(sorted.rbegin(), sorted.rend());
  std::printf("  misrecognitions (actual -> predicted: count), %d of %d queries:\n",
              cm.total() - static_cast<int>(cm.accuracy() * cm.total() + 0.5), cm.total());
  for (std::size_t i = 0; i < sorted.size() && i < 15; ++i)
    std::printf("    %-40s %d\n", sorted[i].second.c_str(), sorted[i].first);
}

// --diagnose LABEL: models from half the 10-object study's views (as the
// timing part), then for every other view of LABEL each model's candidate
// status, registration (fitness, 6-DOF) and the recognition error terms.
void diagnose(const std::vector<TruthView>& tv, const MergeDecision& decide,
              const std::string& label) {
  std::vector<View> train;
  std::vector<const TruthView*> test;
  std::map<std::string, int> seen;
  for (const auto& t : tv) {
    if (seen[t.view.label]++ % 2 == 0)
      train.push_back(t.view);
    else if (t.view.label == label)
      test.push_back(&t);
  }
  auto models = build_models(train, decide);
  if (!models) return;
  Recognizer rec;
  for (auto& m : *models) {
    if (m.label == label)
      std::printf("model %lld (%s): %zu views, %zu points\n", static_cast<long long>(m.id),
                  m.label.c_str(), m.member_views.size(), m.cloud.size());
    if (!rec.add_model(m)) std::printf("  model %s failed to prepare\n", m.label.c_str());
  }
  const auto& p = rec.params();
  for (const TruthView* t : test) {
    auto q = prepare_cloud(t->view.cloud, p.prepare);
    if (!q) continue;
    const Eigen::Vector3d up = t->object_to_base.linear().col(2);
    const double tilt = std::acos(std::clamp(up.z(), -1.0, 1.0)) * 180 / 3.14159265358979;
    auto r = rec.recognise(*q);
    std::printf(
        "view %lld: %zu points, tilt %.0f deg, colour (%.0f %.0f %.0f), extents %.3f "
        "%.3f %.3f -> %s err %.3f%s\n",
        static_cast<long long>(t->view.id), q->size(), tilt, q->colour_mean().x(),
        q->colour_mean().y(), q->colour_mean().z(), q->extent_sorted()[0], q->extent_sorted()[1],
        q->extent_sorted()[2], r ? r->label.c_str() : "error", r ? r->error : 0.0,
        r && r->six_dof_pass ? " (6-DOF pass)" : "");
    const auto cands = rec.candidates(*q);
    for (std::size_t i = 0; i < rec.size(); ++i) {
      const ObjectModel& m = rec.model(i);
      const bool cand = std::find(cands.begin(), cands.end(), i) != cands.end();
      if (!cand && m.label != label) continue;
      for (DofMode mode : {DofMode::kGravity4Dof, DofMode::kFull6Dof}) {
        RegistrationParams rp = p.registration;
        rp.mode = mode;
        auto reg = register_clouds(*q, m.prepared, rp);
        if (!reg) continue;
        const MergeMetrics mm = compute_merge_metrics(*q, m.prepared, reg->target_to_base, p.delta);
        const double err = p.alpha * std::min(mm.distance_error / p.distance_scale, 1.0) +
                           (1 - p.alpha) * std::min(mm.colour_error / p.colour_scale, 1.0);
        std::printf("   %-8s %s %s fit %.2f ok %d dErr %.4f cErr %5.1f overlap %.2f err %.3f\n",
                    m.label.c_str(), cand ? "cand" : "----",
                    mode == DofMode::kGravity4Dof ? "4dof" : "6dof", reg->fitness, reg->ok,
                    mm.distance_error, mm.colour_error, mm.overlap, err);
      }
    }
  }
}

int run_db(const Args& a) {
  auto store = storage::open_store("sqlite:" + a.db);
  if (!store) {
    std::fprintf(stderr, "bench_recognition: %s\n", store.error().to_string().c_str());
    return 1;
  }
  auto v10 = study_views(**store, a.study10);
  if (!v10) {
    std::fprintf(stderr, "bench_recognition: %s\n", v10.error().to_string().c_str());
    return 1;
  }
  auto v29 = study_views(**store, a.study29);
  std::printf("database: %zu views of the 10-object study, %zu of the 29-object study\n",
              v10->size(), v29 ? v29->size() : 0);

  // the merge decision, trained as `grasplab learn evaluate` does
  MergeDecision decide = threshold_decision();
  {
    const auto t0 = Clock::now();
    auto pairs = label_pairs_from_truth(*v10, BuildParams{}, a.max_pairs, 1);
    if (pairs) {
      std::vector<MergeMetrics> m;
      std::vector<bool> c;
      for (const auto& lp : *pairs) {
        m.push_back(lp.metrics);
        c.push_back(lp.correct);
      }
      const auto pos = static_cast<std::size_t>(std::count(c.begin(), c.end(), true));
      if (pos >= 2 && m.size() - pos >= 2) {
        const int folds =
            static_cast<int>(std::min<std::size_t>(10, std::min(pos, m.size() - pos)));
        auto sel = select_merge_classifier(m, c, folds, 1);
        if (sel) {
          decide = tree_decision(*sel);
          std::printf(
              "merge tree: %zu pairs (%zu correct by ground truth), CV accuracy %.1f %%, FPR "
              "%.1f %% (%.1f s)\n",
              m.size(), pos, 100 * sel->cv.accuracy(), 100 * sel->cv.false_positive_rate(),
              ms(t0, Clock::now()) / 1000);
        }
      }
    }
  }

  if (!a.diagnose.empty()) {
    diagnose(*v10, decide, a.diagnose);
    return 0;
  }
  if (a.timing && !v10->empty()) {
    // models of the 10 objects from half the views, then recoloured copies
    // to reach 30 and 100 (the index has to sort them out), queries = the
    // other half
    std::vector<View> train, test;
    std::map<std::string, int> seen;
    for (const auto& t : *v10) (seen[t.view.label]++ % 2 == 0 ? train : test).push_back(t.view);
    // the model databases, built with a path's preparation and registration
    auto databases = [&](const RecognitionParams& path) {
      BuildParams bp;
      bp.prepare = path.prepare;
      bp.registration = path.registration;
      std::vector<Database> dbs;
      auto base = build_models(train, decide, bp);
      if (!base || base->empty()) return dbs;
      std::stable_sort(base->begin(), base->end(), [](const auto& x, const auto& y) {
        return x.member_views.size() > y.member_views.size();
      });
      for (std::size_t n : {10u, 30u, 100u}) {
        Database db;
        for (std::size_t i = 0; i < n; ++i) {
          ObjectModel m = (*base)[i % base->size()];
          m.id = static_cast<std::int64_t>(i) + 1;
          if (i >= base->size()) {
            for (auto& pt : m.cloud.points) pt.r = static_cast<std::uint8_t>((pt.r + 37 * i) % 256);
            m.prepared = {};
            m.label += "_" + std::to_string(i);
          }
          db.models.push_back(std::move(m));
        }
        for (const auto& v : test) db.queries.emplace_back(v.label, v.cloud);
        dbs.push_back(std::move(db));
      }
      return dbs;
    };
    if (a.old_path)
      time_queries("recognition per query, simulator head-camera views, PREVIOUS path",
                   databases(old_path()), old_path());
    time_queries("recognition per query, simulator head-camera views",
                 databases(RecognitionParams{}));
  }

  // accuracy with the given recognition path (models built with its
  // preparation and registration too)
  auto accuracy = [&](const RecognitionParams& path, const char* tag) {
    RecognitionEvalParams rp;
    rp.recognition = path;
    rp.build.prepare = path.prepare;
    rp.build.registration = path.registration;
    std::printf("-- accuracy, %s\n", tag);
    auto t0 = Clock::now();
    auto sub = evaluate_recognition_subsampling(plain(*v10), decide, rp);
    if (sub) {
      std::printf("== recognition, 10 objects, repeated random sub-sampling (5 iterations)\n");
      std::printf("  accuracy %.1f %% ± %.1f (paper 88.7 %% ± 5.1)   [", 100 * sub->mean,
                  100 * sub->sd);
      for (double x : sub->accuracies) std::printf(" %.1f", 100 * x);
      std::printf(" ]  %.1f s\n", ms(t0, Clock::now()) / 1000);
      print_confusions(sub->confusion);
    } else {
      std::printf("sub-sampling failed: %s\n", sub.error().to_string().c_str());
    }
    if (v29 && !v29->empty()) {
      t0 = Clock::now();
      auto hold = evaluate_holdout_swap(plain(*v29), decide, rp);
      if (hold) {
        std::printf("== recognition, %zu-label set, holdout with swap\n",
                    hold->confusion.labels.size());
        std::printf("  accuracy %.1f %% (A->B %.1f, B->A %.1f; paper 83.93 %%)  %.1f s\n",
                    100 * hold->mean, 100 * hold->accuracy_ab, 100 * hold->accuracy_ba,
                    ms(t0, Clock::now()) / 1000);
        print_confusions(hold->confusion);
      }
    }
  };
  if (a.accuracy) {
    if (a.old_path) accuracy(old_path(), "PREVIOUS path");
    accuracy(RecognitionParams{}, "current path");
    print_load();
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // figures appear as they are measured
  Args a;
  int queries = 40;
  for (int i = 1; i < argc; ++i) {
    const bool has = i + 1 < argc;
    if (!std::strcmp(argv[i], "--db") && has)
      a.db = argv[++i];
    else if (!std::strcmp(argv[i], "--study10") && has)
      a.study10 = argv[++i];
    else if (!std::strcmp(argv[i], "--study29") && has)
      a.study29 = argv[++i];
    else if (!std::strcmp(argv[i], "--max-pairs") && has)
      a.max_pairs = static_cast<std::size_t>(std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--queries") && has)
      queries = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--no-timing"))
      a.timing = false;
    else if (!std::strcmp(argv[i], "--diagnose") && has)
      a.diagnose = argv[++i];
    else if (!std::strcmp(argv[i], "--old-path"))
      a.old_path = true;
    else if (!std::strcmp(argv[i], "--no-synthetic"))
      a.synthetic = false;
    else if (!std::strcmp(argv[i], "--no-accuracy"))
      a.accuracy = false;
    else {
      std::fprintf(stderr,
                   "usage: bench_recognition [--db FILE] [--queries N] [--no-timing] "
                   "[--no-accuracy] [--no-synthetic] [--study10 NAME] [--study29 NAME] "
                   "[--max-pairs N] [--diagnose LABEL] [--old-path]\n");
      return 2;
    }
  }
  if (a.timing && a.synthetic && a.diagnose.empty()) {
    std::mt19937_64 rng(2026);
    std::vector<Database> dbs;
    for (std::size_t n : {10u, 30u, 100u}) {
      dbs.push_back(synthetic_database(n, rng));
      if (static_cast<int>(dbs.back().queries.size()) > queries)
        dbs.back().queries.resize(static_cast<std::size_t>(queries));
    }
    if (a.old_path)
      time_queries("recognition per query, synthetic views, PREVIOUS path", dbs, old_path());
    time_queries("recognition per query, synthetic Kinect-like views (one model per object)", dbs);
  }
  if (!a.db.empty()) return run_db(a);
  return 0;
}
