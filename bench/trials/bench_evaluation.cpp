// The accuracy figures of `grasplab learn evaluate` on a moderate simulated
// run: generates the data sets into a temporary SQLite database (crowd and
// expert demonstrations of the 10 objects, crowd demonstrations of the 29
// objects, crowd and expert demonstrations of the property objects), runs
// the evaluation and prints the headline figures; the report is left in
// the output directory.
// usage: bench_evaluation [--views N] [--views29 N] [--eval-trials N] [--out DIR] [--no-grasps]
#include <unistd.h>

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

int main(int argc, char** argv) {
  int views = 8, views29 = 6, eval_trials = 6;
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
    else if (!std::strcmp(argv[i], "--out") && has)
      out = argv[++i];
    else if (!std::strcmp(argv[i], "--no-grasps"))
      grasps = false;
    else {
      std::fprintf(
          stderr,
          "usage: bench_evaluation [--views N] [--views29 N] [--eval-trials N] [--out DIR] "
          "[--no-grasps]\n");
      return 2;
    }
  }
  if (views < 2 || views > 100 || views29 < 2 || views29 > 100 || eval_trials < 1 ||
      eval_trials > 100) {
    std::fprintf(stderr, "bench_evaluation: views 2..100, eval trials 1..100\n");
    return 2;
  }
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
  ep.grasps = grasps;
  auto r = trials::run_evaluate(**store, ep, [](const std::string& stage, int done, int total) {
    std::fprintf(stderr, "  %s %d/%d\n", stage.c_str(), done, total);
  });
  if (!r) {
    std::fprintf(stderr, "evaluate: %s\n", r.error().to_string().c_str());
    return 1;
  }
  std::printf("report: %s/report.md\n", out.c_str());
  for (const auto& [k, v] : r->headline) std::printf("  %-48s %s\n", k.c_str(), v.c_str());
  store->reset();
  std::error_code ec;
  std::filesystem::remove_all(tmpl, ec);
  return 0;
}
