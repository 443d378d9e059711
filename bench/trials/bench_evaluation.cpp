// The accuracy figures of `grasplab learn evaluate` on a moderate simulated
// run: generates the data sets into a temporary SQLite database (crowd and
// expert demonstrations of the 10 objects, crowd demonstrations of the 29
// objects, crowd and expert demonstrations of the property objects), runs
// the evaluation and prints the headline figures; the report is left in
// the output directory.
// The load average (getloadavg) is printed at the start and the end: the
// machine is shared, so wall times are only comparable at similar load.
// usage: bench_evaluation [--views N] [--views29 N] [--eval-trials N] [--max-grasps K]
//                         [--training-trials N] [--threads N] [--out DIR] [--no-grasps]
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include "grasplab/storage/store.hpp"
#include "grasplab/trials/demonstration_generator.hpp"
#include "grasplab/trials/learning_runs.hpp"
#include "grasplab/trials/object_sets.hpp"

using namespace grasplab;

namespace {

void print_load(const char* when) {
  double load[3] = {0, 0, 0};
  if (getloadavg(load, 3) == 3)
    std::printf("load average %s: %.2f %.2f %.2f\n", when, load[0], load[1], load[2]);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  int views = 8, views29 = 6, eval_trials = 10, max_grasps = 8, training_trials = 120, threads = 2;
  std::string out = "bench_evaluation_report";
  bool grasps = true;
  for (int i = 1; i < argc; ++i) {
    const bool has = i + 1 < argc;
    if (!std::strcmp(argv[i], "--views") && has)
      views = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--views29") && has)
      views29 = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--eval-trials") && has)
      eval_trials = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--max-grasps") && has)
      max_grasps = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--training-trials") && has)
      training_trials = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--threads") && has)
      threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--out") && has)
      out = argv[++i];
    else if (!std::strcmp(argv[i], "--no-grasps"))
      grasps = false;
    else {
      std::fprintf(
          stderr,
          "usage: bench_evaluation [--views N] [--views29 N] [--eval-trials N] [--max-grasps K] "
          "[--training-trials N] [--threads N] [--out DIR] [--no-grasps]\n");
      return 2;
    }
  }
  if (views < 2 || views > 100 || views29 < 2 || views29 > 100 || eval_trials < 1 ||
      eval_trials > 100 || max_grasps < 1 || max_grasps > 100 || training_trials < 1 ||
      threads < 1 || threads > 16) {
    std::fprintf(stderr,
                 "bench_evaluation: views 2..100, eval trials 1..100, max grasps 1..100, "
                 "training trials >= 1, threads 1..16\n");
    return 2;
  }
  print_load("at start");
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  std::string tmpl = (std::filesystem::temp_directory_path() / "grasplab_bench_XXXXXX").string();
  if (!mkdtemp(tmpl.data())) return 1;
  const std::string db = tmpl + "/lab.db";
  auto store = storage::open_store("sqlite:" + db);
  if (!store) {
    std::fprintf(stderr, "%s\n", store.error().to_string().c_str());
    return 1;
  }
  struct Set {
    const char* study;
    std::vector<sim::ObjectSpec> objects;
    trials::DemoProfile profile;
    int views;
  };
  std::vector<Set> sets = {
      {"simulated crowd (10 objects)", trials::ten_objects(), trials::DemoProfile::kCrowd, views},
      {"simulated expert (10 objects)", trials::ten_objects(), trials::DemoProfile::kExpert, views},
      {"simulated crowd (29 objects)", trials::twenty_nine_objects(), trials::DemoProfile::kCrowd,
       views29},
      {"simulated crowd (properties)", trials::property_objects(), trials::DemoProfile::kCrowd,
       views},
      {"simulated expert (properties)", trials::property_objects(), trials::DemoProfile::kExpert,
       views},
  };
  for (std::size_t i = 0; i < sets.size(); ++i) {
    if (!grasps && (i == 1 || i >= 3)) continue;
    trials::GenerateParams gp;
    gp.objects = sets[i].objects;
    gp.profile = sets[i].profile;
    gp.views_per_object = sets[i].views;
    gp.mislabel_rate = gp.profile == trials::DemoProfile::kCrowd ? 0.03 : 0.0;
    gp.study_name = sets[i].study;
    gp.head_image = false;
    gp.seed = 10 + i;
    auto rep = trials::generate_demonstrations(**store, gp);
    if (!rep) {
      std::fprintf(stderr, "generate: %s\n", rep.error().to_string().c_str());
      return 1;
    }
    std::printf("%-32s %4d demonstrations, %4d attempts, %.1f s (%.0f ms per attempt)\n",
                sets[i].study, rep->demonstrations, rep->attempts, rep->seconds,
                1000 * rep->seconds / std::max(1, rep->attempts));
    std::fflush(stdout);
  }
  trials::EvaluateParams ep;
  ep.out_dir = out;
  ep.eval_trials = eval_trials;
  ep.max_grasps = static_cast<std::size_t>(max_grasps);
  ep.max_training_trials = training_trials;
  ep.threads = threads;
  ep.grasps = grasps;
  const double t_eval = elapsed();
  print_load("before the evaluation");
  auto r = trials::run_evaluate(**store, ep, [&](const std::string& stage, int done, int total) {
    std::fprintf(stderr, "  [%6.1f s] %s %d/%d\n", elapsed(), stage.c_str(), done, total);
  });
  if (!r) {
    std::fprintf(stderr, "evaluate: %s\n", r.error().to_string().c_str());
    return 1;
  }
  std::printf("report: %s/report.md\n", out.c_str());
  for (const auto& [k, v] : r->headline) std::printf("  %-48s %s\n", k.c_str(), v.c_str());
  std::printf("data generation %.1f s, evaluation %.1f s (grasp trials %.1f s), total %.1f s\n",
              t_eval, elapsed() - t_eval, r->grasp_seconds, elapsed());
  for (const trials::GraspObjectResult& g : r->grasps)
    std::printf("  %-17s %-12s %-9s %2d/%-2d  trained %zu, high %zu, training trials %d, %.1f s\n",
                g.section.c_str(), g.object.c_str(), g.source.c_str(), g.eval_successes,
                g.eval_trials, g.trained, g.high, g.training_trials, g.seconds);
  print_load("at the end");
  store->reset();
  std::error_code ec;
  std::filesystem::remove_all(tmpl, ec);
  return 0;
}
