// `grasplab learn ...`: the learning core on a database.
//   grasplab learn generate --db lab.db --objects 10 --views 10 --profile crowd
//   grasplab learn pairs --db lab.db --auto-label
//   grasplab learn train-tree --db lab.db --labels simulation
//   grasplab learn build-models --db lab.db
//   grasplab learn train-grasps --db lab.db --max-grasps 8
//   grasplab learn recognise --db lab.db --cloud view.pcd [--json]
//   grasplab learn register A.pcd B.pcd [--json] [--out merged.pcd]
//   grasplab learn import --db lab.db --study NAME recorded/
//   grasplab learn export-models --db lab.db --out models/
//   grasplab learn evaluate --db lab.db --out report/
//   grasplab learn runs --db lab.db
// Exit codes: 0 ok, 1 the run failed, 2 bad usage (flag named on stderr).
#include "cli_learn.hpp"

#include "cli_learn_internal.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/recognition.hpp"
#include "grasplab/sim/mesh_import.hpp"
#include "grasplab/storage/pg_store.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/demonstration_generator.hpp"
#include "grasplab/trials/demonstration_import.hpp"
#include "grasplab/trials/learning_runs.hpp"
#include "grasplab/trials/object_intake.hpp"
#include "grasplab/trials/object_sets.hpp"

namespace grasplab::cli {
namespace learn {
namespace {

const std::vector<Sub>& subcommands() {
  static const std::vector<Sub> kSubs = {
      {"generate",
       "simulated demonstrations with ground truth, recorded in the database",
       "  --db FILE             database (created when missing)\n"
       "  --objects SET         10 | 29 | properties (default 10)\n"
       "  --views N             demonstrations per object, 1..500 (default 10)\n"
       "  --profile P           crowd | expert (default crowd)\n"
       "  --seed S              seed, 0..2^63 (default 1)\n"
       "  --mislabel-rate R     crowd label errors, 0..0.5 (default 0.03 crowd, 0 expert)\n"
       "  --attempts N          pickup attempts per wanted demonstration, 1..50 (default 6)\n"
       "  --study NAME          study name (default \"simulated <profile> (<set> objects)\")\n"
       "  --object-file F.json  an imported mesh object (docs/object-description.md);\n"
       "                        repeatable; without --objects only these objects are used\n"
       "  --object-set NAME     the objects of an object set of the database's library\n"
       "                        ('grasplab objects', POST /api/object-sets) or any\n"
       "                        environment object_set value; instead of --objects\n"
       "  --varied-poses        lay each object as its description's resting rule allows\n"
       "                        (upright, a stable face, a free drop) instead of upright;\n"
       "                        on by itself for a set that asks for varied poses\n"
       "  --no-images           do not store head camera images\n",
       {"--db", "--objects", "--views", "--profile", "--seed", "--mislabel-rate", "--attempts",
        "--study", "--object-file", "--object-set"},
       {"--no-images", "--varied-poses"},
       {"--object-file"}},
      {"pairs",
       "propose candidate merge pairs (transform metrics) for yes/no labelling",
       "  --db FILE             database\n"
       "  --study ID            only demonstrations of this study\n"
       "  --label L             only demonstrations with this label\n"
       "  --max-pairs N         seeded sample of same-label pairs, 1..100000 (default 200)\n"
       "  --seed S              (default 1)\n"
       "  --auto-label          label pairs from simulation ground truth where it exists\n"
       "  --similar-pairs N     with --auto-label: also N pairs of different but similar\n"
       "                        objects (wrong merges), 0..100000 (default 100)\n",
       {"--db", "--study", "--label", "--max-pairs", "--seed", "--similar-pairs"},
       {"--auto-label"}},
      {"train-tree",
       "train the C4.5 merge classifier on labelled pairs (cross-validated)",
       "  --db FILE             database\n"
       "  --labels SRC          researcher | simulation | any (default any)\n"
       "  --folds K             cross-validation folds, 2..20 (default 10)\n"
       "  --seed S              (default 1)\n",
       {"--db", "--labels", "--folds", "--seed"},
       {}},
      {"build-models",
       "build object models from the demonstrations (Algorithm 1)",
       "  --db FILE             database\n"
       "  --study ID            only demonstrations of this study\n"
       "  --label L             only demonstrations with this label\n"
       "  --seed S              random edge order (default 1)\n"
       "  --all-labels          one graph over all demonstrations instead of one per label\n",
       {"--db", "--study", "--label", "--seed"},
       {"--all-labels"}},
      {"recognise",
       "recognise segmented clouds (PCD) against the stored models",
       "  --db FILE             database with models ('learn build-models')\n"
       "  --cloud FILE.pcd      query cloud in base_link (repeatable; plain file arguments\n"
       "                        work too). A file with a 'label' field (as 'grasplab sim\n"
       "                        snapshot --clouds' writes) is recognised cluster by cluster\n"
       "  --clouds DIR          every *.pcd file of DIR (sorted by name, at most 10000)\n"
       "  --json                one JSON document on stdout: per cloud/cluster the label,\n"
       "                        model, error, metrics, full pose, grasps and runner-ups\n"
       "  --alpha A             distance vs colour weight, 0..1 (default 0.5)\n"
       "  --unknown-threshold T error above which the answer is unknown, 0..1 (default 0.4)\n"
       "  --all-candidates      register every proposed model (the runner-ups' errors are\n"
       "                        then complete; by default a clear match ends the search)\n"
       "  --min-points N        smaller clusters are reported as too small, 1..100000\n"
       "                        (default 50)\n",
       {"--db", "--cloud", "--clouds", "--alpha", "--unknown-threshold", "--min-points"},
       {"--json", "--all-candidates"},
       {"--cloud"},
       10000},
      {"register",
       "register cloud B onto cloud A: transform, fit, merge metrics, the tree's verdict",
       "  A.pcd B.pcd           the base and the target cloud (one object each)\n"
       "  --json                one JSON document on stdout\n"
       "  --out FILE.pcd        write the merged cloud (A + B moved onto A, 3 mm voxels)\n"
       "  --tree FILE.json      merge tree: a tree JSON or a train_merge_tree run report\n"
       "  --db FILE             use the newest trained merge tree of this database\n"
       "  --mode M              4dof | 6dof | auto (default auto: 6-DOF when 4-DOF fits poorly)\n"
       "  --seed S              RANSAC seed (default 1)\n",
       {"--out", "--tree", "--db", "--mode", "--seed"},
       {"--json"},
       {},
       2},
      {"import",
       "import demonstrations recorded elsewhere (PCD + JSON per demonstration) into a study",
       "  --db FILE             database (created when missing)\n"
       "  --study ID|NAME       study id, or name (created when no study has it)\n"
       "  DIR                   folder of NAME.pcd + NAME.json pairs (docs/import.md)\n"
       "  --max-files N         refuse folders with more PCD files, 1..100000 (default 10000)\n"
       "  --skip-bad            import the good files when some are rejected (default:\n"
       "                        any rejected file means nothing is imported)\n"
       "  --dry-run             check every file, import nothing\n",
       {"--db", "--study", "--max-files"},
       {"--dry-run", "--skip-bad"},
       {},
       1},
      {"export-models",
       "write every object model as PCD (merged cloud) + JSON (views, grasps) for outside use",
       "  --db FILE             database with models\n"
       "  --out DIR             output directory (created; existing model files replaced)\n"
       "  --label L             only models with this label\n",
       {"--db", "--out", "--label"},
       {}},
      {"train-grasps",
       "epsilon-greedy grasp training with simulated trials (Algorithm 2)",
       "  --db FILE             database\n"
       "  --label L             only models with this label\n"
       "  --model ID            only this model\n"
       "  --trials N            at most N trials per model, 1..100000 (default 300)\n"
       "  --max-grasps K        train a seeded subset of K grasps per model, 0 = all\n"
       "                        (default 12: with epsilon x0.975 per trial the expected number\n"
       "                        of exploring trials is at most 40, so 3 x K should stay below)\n"
       "  --seed S              (default 1)\n"
       "  --object-file F.json  an imported mesh object the models may be of (the one given\n"
       "                        to 'learn generate --object-file'); repeatable\n"
       "  --object-set NAME     the library objects of this object set (the one given to\n"
       "                        'learn generate --object-set')\n"
       "  --varied-poses        trials lay the object as its resting rule allows (on by\n"
       "                        itself for a set that asks for varied poses)\n",
       {"--db", "--label", "--model", "--trials", "--max-grasps", "--seed", "--object-file",
        "--object-set"},
       {"--varied-poses"},
       {"--object-file"}},
      {"evaluate",
       "the paper's evaluations on simulated data: a Markdown report with SVG plots",
       "  --db FILE             database (with 'learn generate' data)\n"
       "  --out DIR             report directory (report.md + SVG files)\n"
       "  --seed S              (default 1)\n"
       "  --folds K             tree cross-validation folds, 2..20 (default 10)\n"
       "  --max-pairs N         same-label merge pairs labelled from ground truth (default 200)\n"
       "  --similar-pairs N     pairs of different but similar objects (default 120)\n"
       "  --iterations N        recognition sub-sampling iterations, 1..50 (default 5)\n"
       "  --max-grasps K        grasps trained per model (default 8)\n"
       "  --eval-trials N       fresh trials per object and grasp source, 1..1000 (default 8)\n"
       "  --training-trials N   Algorithm 2 stops after N trials per model, 1..100000\n"
       "                        (default 120; 8 grasps x 3 attempts take ~36)\n"
       "  --threads N           worker threads for the grasp trials, one simulator each,\n"
       "                        1..16 (default 2; the figures do not depend on it)\n"
       "  --crowd-study ID      crowd demonstrations, 10 objects (default: by name)\n"
       "  --expert-study ID     expert demonstrations, 10 objects\n"
       "  --holdout-study ID    29-object demonstrations for holdout with swap\n"
       "  --property-crowd-study ID, --property-expert-study ID   Fig. 17 objects\n"
       "  --object-set NAME     evaluate on this object set's objects in place of the 10\n"
       "                        built-in ones (studies default to those 'learn generate\n"
       "                        --object-set NAME' made; the 29-object and property\n"
       "                        sections only with their --*-study)\n"
       "  --varied-poses        grasp trials and fresh scenes lay objects as their resting\n"
       "                        rules allow (on by itself for a set that asks for it)\n"
       "  --no-grasps           skip the simulated grasp sections\n",
       {"--db", "--out", "--seed", "--folds", "--max-pairs", "--iterations", "--max-grasps",
        "--similar-pairs", "--eval-trials", "--training-trials", "--threads", "--crowd-study",
        "--expert-study", "--holdout-study", "--property-crowd-study", "--property-expert-study",
        "--object-set"},
       {"--no-grasps", "--varied-poses"}},
      {"runs",
       "list learning runs, newest first",
       "  --db FILE             database\n"
       "  --limit N             1..1000 (default 20)\n",
       {"--db", "--limit"},
       {}},
  };
  return kSubs;
}

void usage(std::FILE* out) {
  std::fputs(
      "usage: grasplab learn <subcommand> [options]   (--help after a subcommand for its "
      "options)\n\n",
      out);
  for (const Sub& s : subcommands()) std::fprintf(out, "  %-13s %s\n", s.name, s.summary);
}

// Strict flag parsing; prints the error naming the flag.
bool parse(int argc, char** argv, Args& a, bool& help) {
  help = false;
  for (int i = 2; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") {
      help = true;
      return true;
    }
    if (a.sub->switches.count(flag)) {
      a.switches.insert(flag);
      continue;
    }
    if (flag.size() > 1 && flag[0] == '-' && !a.sub->value_flags.count(flag)) {
      std::fprintf(stderr, "grasplab learn %s: unknown option '%s' (see --help)\n", a.sub->name,
                   flag.c_str());
      return false;
    }
    if (!a.sub->value_flags.count(flag)) {
      if (a.positional.size() >= a.sub->max_positional) {
        if (a.sub->max_positional == 0)
          std::fprintf(stderr, "grasplab learn %s: unexpected argument '%s' (see --help)\n",
                       a.sub->name, flag.c_str());
        else
          std::fprintf(stderr, "grasplab learn %s: at most %zu file arguments (got '%s' too)\n",
                       a.sub->name, a.sub->max_positional, flag.c_str());
        return false;
      }
      a.positional.push_back(flag);
      continue;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "grasplab learn %s: %s needs a value\n", a.sub->name, flag.c_str());
      return false;
    }
    const bool repeatable = a.sub->repeatable.count(flag) > 0;
    if (a.values.count(flag) && !repeatable) {
      std::fprintf(stderr, "grasplab learn %s: %s given twice\n", a.sub->name, flag.c_str());
      return false;
    }
    if (repeatable && a.all[flag].size() >= 1000) {
      std::fprintf(stderr, "grasplab learn %s: %s given more than 1000 times\n", a.sub->name,
                   flag.c_str());
      return false;
    }
    a.values[flag] = argv[++i];
    a.all[flag].push_back(argv[i]);
  }
  return true;
}

}  // namespace

bool number(const Args& a, const std::string& flag, double lo, double hi, double& out) {
  auto it = a.values.find(flag);
  if (it == a.values.end()) return true;
  char* end = nullptr;
  const double v = std::strtod(it->second.c_str(), &end);
  if (it->second.empty() || !end || *end != '\0' || !(v >= lo && v <= hi)) {
    std::fprintf(stderr, "grasplab learn %s: %s must be a number in %g .. %g (got '%s')\n",
                 a.sub->name, flag.c_str(), lo, hi, it->second.c_str());
    return false;
  }
  out = v;
  return true;
}

bool whole_number(const Args& a, const std::string& flag, double lo, double hi, double& v) {
  if (!number(a, flag, lo, hi, v)) return false;
  if (v != static_cast<double>(static_cast<long long>(v))) {
    std::fprintf(stderr, "grasplab learn %s: %s must be a whole number\n", a.sub->name,
                 flag.c_str());
    return false;
  }
  return true;
}

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::unique_ptr<storage::Store> open_db(const Args& a, bool create, int& code) {
  auto it = a.values.find("--db");
  if (it == a.values.end()) {
    std::fprintf(stderr, "grasplab learn %s: --db FILE is required\n", a.sub->name);
    code = 2;
    return nullptr;
  }
  std::error_code ec;
  if (!create && !std::filesystem::is_regular_file(it->second, ec)) {
    std::fprintf(stderr, "grasplab learn %s: --db: no database file '%s'\n", a.sub->name,
                 it->second.c_str());
    code = 2;
    return nullptr;
  }
  auto s = storage::open_store(storage::is_pg_location(it->second) ? it->second
                                                                   : "sqlite:" + it->second);
  if (!s) {
    std::fprintf(stderr, "grasplab learn %s: --db: %s\n", a.sub->name,
                 s.error().to_string().c_str());
    code = 2;
    return nullptr;
  }
  return std::move(s).value();
}

int fail(const Args& a, const Error& e) {
  std::fprintf(stderr, "grasplab learn %s: %s\n", a.sub->name, e.to_string().c_str());
  return 1;
}

Result<std::string> read_file(const std::string& path, std::size_t max_bytes) {
  return trials::read_file_bounded(path, max_bytes);
}

namespace {

// Progress on stderr: stage, done/total, elapsed, ETA; at most ~1 line a second.
class ProgressPrinter {
 public:
  explicit ProgressPrinter(std::string name) : name_(std::move(name)) {}
  trials::RunProgress callback() {
    return [this](const std::string& stage, int done, int total) { report(stage, done, total); };
  }
  void report(const std::string& stage, int done, int total) {
    const auto now = std::chrono::steady_clock::now();
    if (stage != stage_) {
      stage_ = stage;
      stage_start_ = now;
    }
    const double since = std::chrono::duration<double>(now - last_).count();
    if (done < total && since < 1.0 && done != 0) return;
    last_ = now;
    const double el = std::chrono::duration<double>(now - stage_start_).count();
    if (done > 0 && done < total) {
      const double eta = el / done * (total - done);
      std::fprintf(stderr, "grasplab learn %s: %s %d/%d, %.1f s elapsed, ETA %.0f s\n",
                   name_.c_str(), stage.c_str(), done, total, el, eta);
    } else {
      std::fprintf(stderr, "grasplab learn %s: %s %d/%d, %.1f s elapsed\n", name_.c_str(),
                   stage.c_str(), done, total, el);
    }
  }

 private:
  std::string name_, stage_;
  std::chrono::steady_clock::time_point stage_start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_{};
};

bool load_filter(const Args& a, learning::LoadFilter& f) {
  if (a.values.count("--study")) {
    std::int64_t id = 0;
    if (!integer(a, "--study", 1, 9.0e15, id)) return false;
    f.study_id = id;
  }
  if (auto it = a.values.find("--label"); it != a.values.end()) f.label = it->second;
  return true;
}

int cmd_generate(const Args& a) {
  trials::GenerateParams p;
  const bool files = a.all.count("--object-file") > 0;
  const bool library = a.values.count("--object-set") > 0;
  if (library && a.values.count("--objects")) {
    std::fprintf(stderr, "grasplab learn generate: give --objects or --object-set, not both\n");
    return 2;
  }
  // imported objects alone unless a built-in set is asked for too
  const std::string set =
      a.values.count("--objects") ? a.values.at("--objects") : (files || library ? "" : "10");
  if (set.empty())
    p.objects.clear();
  else if (set == "10")
    p.objects = trials::ten_objects();
  else if (set == "29")
    p.objects = trials::twenty_nine_objects();
  else if (set == "properties")
    p.objects = trials::property_objects();
  else {
    std::fprintf(stderr, "grasplab learn generate: --objects must be 10, 29 or properties\n");
    return 2;
  }
  std::string imported;  // names of the --object-file objects, for the study name
  if (library) imported = "set " + a.values.at("--object-set");
  if (files) {
    if (a.all.at("--object-file").size() > 32) {
      std::fprintf(stderr, "grasplab learn generate: at most 32 --object-file\n");
      return 2;
    }
    for (const std::string& f : a.all.at("--object-file")) {
      Result<sim::ObjectSpec> spec = sim::load_object_description(f);
      if (!spec) {
        std::fprintf(stderr, "grasplab learn generate: --object-file %s: %s\n", f.c_str(),
                     spec.error().to_string().c_str());
        return 2;
      }
      for (const sim::ObjectSpec& o : p.objects)
        if (o.name == spec->name) {
          std::fprintf(stderr,
                       "grasplab learn generate: --object-file %s: object name '%s' is already "
                       "in the set (names must be unique)\n",
                       f.c_str(), o.name.c_str());
          return 2;
        }
      imported += (imported.empty() ? "" : ", ") + spec->name;
      p.objects.push_back(std::move(spec.value()));
    }
  }
  const std::string prof = a.values.count("--profile") ? a.values.at("--profile") : "crowd";
  auto profile = trials::profile_from_string(prof);
  if (!profile) {
    std::fprintf(stderr, "grasplab learn generate: --profile must be crowd or expert\n");
    return 2;
  }
  p.profile = *profile;
  p.mislabel_rate = p.profile == trials::DemoProfile::kCrowd ? 0.03 : 0.0;
  if (!integer(a, "--views", 1, 500, p.views_per_object) ||
      !integer(a, "--seed", 0, 9.2e18, p.seed) ||
      !number(a, "--mislabel-rate", 0, 0.5, p.mislabel_rate) ||
      !integer(a, "--attempts", 1, 50, p.max_attempts_per_view))
    return 2;
  p.head_image = !a.has("--no-images");
  if (a.values.count("--study"))
    p.study_name = a.values.at("--study");
  else
    p.study_name = "simulated " + prof + " (" +
                   (set.empty()           ? std::string()
                    : set == "properties" ? set
                                          : set + " objects") +
                   (imported.empty() ? "" : (set.empty() ? "" : " + ") + imported) + ")";
  if (p.study_name.size() > 200) p.study_name.resize(200);
  int code = 0;
  auto store = open_db(a, true, code);
  if (!store) return code;
  if (library) {
    // the library set's objects come first, then any --object-file ones
    const std::string& name = a.values.at("--object-set");
    Result<trials::ResolvedObjectSet> r = trials::resolve_object_set(*store, name);
    if (!r) {
      std::fprintf(stderr, "grasplab learn generate: --object-set %s: %s\n", name.c_str(),
                   r.error().to_string().c_str());
      return 2;
    }
    for (const std::string& why : r->problems)
      std::fprintf(stderr, "grasplab learn generate: warning: %s\n", why.c_str());
    for (sim::ObjectSpec& o : r->objects) {
      for (const sim::ObjectSpec& f : p.objects)
        if (f.name == o.name) {
          std::fprintf(stderr,
                       "grasplab learn generate: --object-set %s: object name '%s' is also an "
                       "--object-file's (names must be unique)\n",
                       name.c_str(), o.name.c_str());
          return 2;
        }
    }
    p.objects.insert(p.objects.begin(), std::make_move_iterator(r->objects.begin()),
                     std::make_move_iterator(r->objects.end()));
    p.scene.varied_poses = r->varied_poses;
  }
  if (a.has("--varied-poses")) p.scene.varied_poses = true;
  p.now_ms = now_ms();
  ProgressPrinter pr("generate");
  auto rep = trials::generate_demonstrations(
      *store, p, [&](int done, int total) { pr.report("demonstrations", done, total); });
  if (!rep) return fail(a, rep.error());
  std::printf(
      "study %lld \"%s\": %d demonstrations from %d attempts (%d failed pickups, %d "
      "mislabelled) in %.1f s\n",
      static_cast<long long>(rep->study_id), p.study_name.c_str(), rep->demonstrations,
      rep->attempts, rep->failed_pickups, rep->mislabelled, rep->seconds);
  for (const sim::ObjectSpec& o : p.objects) {
    auto n = rep->per_object.find(o.name);
    std::printf("  %-14s %d", o.name.c_str(), n == rep->per_object.end() ? 0 : n->second);
    if (p.profile == trials::DemoProfile::kExpert) {
      std::printf("  (expert grasp: %s",
                  trials::expert_strategy_name(rep->expert_strategy[o.name]));
      if (auto s2 = rep->expert_second_strategy.find(o.name);
          s2 != rep->expert_second_strategy.end())
        std::printf(", alternating with %s", trials::expert_strategy_name(s2->second));
      std::printf(")");
    }
    std::printf("\n");
  }
  return 0;
}

int cmd_pairs(const Args& a) {
  trials::PairsParams p;
  if (!load_filter(a, p.filter) || !integer(a, "--max-pairs", 1, 100000, p.max_pairs) ||
      !integer(a, "--similar-pairs", 0, 100000, p.similar_pairs) ||
      !integer(a, "--seed", 0, 9.2e18, p.seed))
    return 2;
  p.label_from_truth = a.has("--auto-label");
  int code = 0;
  auto store = open_db(a, false, code);
  if (!store) return code;
  p.now_ms = now_ms();
  ProgressPrinter pr("pairs");
  auto r = trials::run_propose_pairs(*store, p, pr.callback());
  if (!r) return fail(a, r.error());
  std::printf(
      "run %lld: %d merge pairs stored (%d correct, %d wrong by ground truth, %d to label "
      "on the web page)\n",
      static_cast<long long>(r->run_id), r->proposed, r->correct, r->wrong, r->unlabelled);
  if (p.label_from_truth)
    std::printf("  wrong: %d pairs of different but similar objects, %d mislabelled pairs\n",
                r->similar_object, r->mislabelled);
  return 0;
}

int cmd_train_tree(const Args& a) {
  trials::TrainTreeParams p;
  const std::string labels = a.values.count("--labels") ? a.values.at("--labels") : "any";
  if (labels == "researcher")
    p.labels = trials::PairLabels::kResearcher;
  else if (labels == "simulation")
    p.labels = trials::PairLabels::kSimulation;
  else if (labels == "any")
    p.labels = trials::PairLabels::kAny;
  else {
    std::fprintf(stderr,
                 "grasplab learn train-tree: --labels must be researcher, simulation or any\n");
    return 2;
  }
  if (!integer(a, "--folds", 2, 20, p.folds) || !integer(a, "--seed", 0, 9.2e18, p.seed)) return 2;
  int code = 0;
  auto store = open_db(a, false, code);
  if (!store) return code;
  p.now_ms = now_ms();
  auto r = trials::run_train_tree(*store, p);
  if (!r) return fail(a, r.error());
  std::printf("run %lld: trained on %zu pairs (%zu correct)\n%s", static_cast<long long>(r->run_id),
              r->pairs, r->positives, r->classifier.report().c_str());
  return 0;
}

int cmd_build_models(const Args& a) {
  trials::BuildModelsParams p;
  if (!load_filter(a, p.filter) || !integer(a, "--seed", 0, 9.2e18, p.seed)) return 2;
  p.per_label = !a.has("--all-labels");
  int code = 0;
  auto store = open_db(a, false, code);
  if (!store) return code;
  p.now_ms = now_ms();
  ProgressPrinter pr("build-models");
  auto r = trials::run_build_models(*store, p, pr.callback());
  if (!r) return fail(a, r.error());
  std::printf(
      "run %lld: %zu models from %zu demonstrations (%zu skipped), %d registrations, %d "
      "merges, %.1f s, merge decision: %s\n",
      static_cast<long long>(r->run_id), r->model_ids.size(), r->views, r->skipped,
      r->stats.registrations, r->stats.merges, r->stats.seconds, r->decision.c_str());
  return 0;
}

int cmd_train_grasps(const Args& a) {
  trials::TrainGraspsParams p;
  p.training.max_trials = 300;
  p.max_grasps = 12;
  if (auto it = a.values.find("--label"); it != a.values.end()) p.label = it->second;
  if (a.values.count("--model")) {
    std::int64_t id = 0;
    if (!integer(a, "--model", 1, 9.0e15, id)) return 2;
    p.model_id = id;
  }
  if (!integer(a, "--trials", 1, 100000, p.training.max_trials) ||
      !integer(a, "--max-grasps", 0, 100000, p.max_grasps) ||
      !integer(a, "--seed", 0, 9.2e18, p.training.seed))
    return 2;
  if (auto it = a.all.find("--object-file"); it != a.all.end())
    for (const std::string& f : it->second) {
      Result<sim::ObjectSpec> spec = sim::load_object_description(f);
      if (!spec) {
        std::fprintf(stderr, "grasplab learn train-grasps: --object-file %s: %s\n", f.c_str(),
                     spec.error().to_string().c_str());
        return 2;
      }
      p.extra_objects.push_back(std::move(spec.value()));
    }
  int code = 0;
  auto store = open_db(a, false, code);
  if (!store) return code;
  if (auto it = a.values.find("--object-set"); it != a.values.end()) {
    Result<trials::ResolvedObjectSet> r = trials::resolve_object_set(*store, it->second);
    if (!r) {
      std::fprintf(stderr, "grasplab learn train-grasps: --object-set %s: %s\n", it->second.c_str(),
                   r.error().to_string().c_str());
      return 2;
    }
    // the set's built-in members are known already; its library objects are not
    for (sim::ObjectSpec& o : r->objects)
      if (!trials::is_builtin_object_set(o.name)) p.extra_objects.push_back(std::move(o));
    p.varied_poses = r->varied_poses;
  }
  if (a.has("--varied-poses")) p.varied_poses = true;
  p.now_ms = now_ms();
  ProgressPrinter pr("train-grasps");
  auto r = trials::run_train_grasps(*store, p, pr.callback());
  if (!r) return fail(a, r.error());
  std::printf("run %lld: %zu models, %d simulated trials, %.0f ms per trial\n",
              static_cast<long long>(r->run_id), r->models.size(), r->tester.trials,
              r->tester.mean_ms());
  for (const trials::ModelTraining& m : r->models)
    std::printf(
        "  model %lld %-12s object %-12s grasps %zu, outliers %zu, kept %zu (high %zu, low "
        "%zu), removed %zu, %d/%d trials succeeded%s%s\n",
        static_cast<long long>(m.model_id), m.label.c_str(), m.object.c_str(), m.grasps, m.outliers,
        m.kept, m.high, m.low, m.removed, m.successes, m.trials, m.note.empty() ? "" : " - ",
        m.note.c_str());
  return 0;
}

int cmd_evaluate(const Args& a) {
  trials::EvaluateParams p;
  auto it = a.values.find("--out");
  if (it == a.values.end()) {
    std::fprintf(stderr, "grasplab learn evaluate: --out DIR is required\n");
    return 2;
  }
  p.out_dir = it->second;
  auto study = [&](const char* flag, std::optional<std::int64_t>& out) {
    if (!a.values.count(flag)) return true;
    std::int64_t id = 0;
    if (!integer(a, flag, 1, 9.0e15, id)) return false;
    out = id;
    return true;
  };
  if (!integer(a, "--seed", 0, 9.2e18, p.seed) || !integer(a, "--folds", 2, 20, p.folds) ||
      !integer(a, "--max-pairs", 1, 100000, p.max_pairs) ||
      !integer(a, "--similar-pairs", 0, 100000, p.max_similar_pairs) ||
      !integer(a, "--iterations", 1, 50, p.iterations) ||
      !integer(a, "--max-grasps", 0, 1000, p.max_grasps) ||
      !integer(a, "--eval-trials", 1, 1000, p.eval_trials) ||
      !integer(a, "--training-trials", 1, 100000, p.max_training_trials) ||
      !integer(a, "--threads", 1, 16, p.threads) || !study("--crowd-study", p.crowd_study) ||
      !study("--expert-study", p.expert_study) || !study("--holdout-study", p.holdout_study) ||
      !study("--property-crowd-study", p.property_crowd_study) ||
      !study("--property-expert-study", p.property_expert_study))
    return 2;
  p.grasps = !a.has("--no-grasps");
  int code = 0;
  auto store = open_db(a, false, code);
  if (!store) return code;
  if (auto set = a.values.find("--object-set"); set != a.values.end()) {
    Result<trials::ResolvedObjectSet> r = trials::resolve_object_set(*store, set->second);
    if (!r) {
      std::fprintf(stderr, "grasplab learn evaluate: --object-set %s: %s\n", set->second.c_str(),
                   r.error().to_string().c_str());
      return 2;
    }
    p.set_name = set->second;
    p.set_objects = std::move(r->objects);
    p.varied_poses = r->varied_poses;
  }
  if (a.has("--varied-poses")) p.varied_poses = true;
  p.now_ms = now_ms();
  ProgressPrinter pr("evaluate");
  auto r = trials::run_evaluate(*store, p, pr.callback());
  if (!r) return fail(a, r.error());
  std::printf("run %lld: report written to %s/report.md\n", static_cast<long long>(r->run_id),
              p.out_dir.c_str());
  for (const auto& [k, v] : r->headline) std::printf("  %-45s %s\n", k.c_str(), v.c_str());
  return 0;
}

int cmd_runs(const Args& a) {
  std::int64_t limit = 20;
  if (!integer(a, "--limit", 1, 1000, limit)) return 2;
  int code = 0;
  auto store = open_db(a, false, code);
  if (!store) return code;
  auto runs = store->runs().list(limit);
  if (!runs) return fail(a, runs.error());
  std::printf("%-6s %-20s %-10s %-8s %s\n", "id", "kind", "status", "seconds", "parameters");
  for (const storage::LearningRun& r : *runs) {
    const double secs =
        r.finished_at_ms && r.started_at_ms ? (*r.finished_at_ms - *r.started_at_ms) / 1000.0 : 0.0;
    std::printf("%-6lld %-20s %-10s %-8.1f %s\n", static_cast<long long>(r.id), r.kind.c_str(),
                std::string(storage::to_string(r.status)).c_str(), secs,
                r.parameters_json.substr(0, 100).c_str());
  }
  return 0;
}

}  // namespace
}  // namespace learn

int run_learn_command(int argc, char** argv) {
  using namespace learn;
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    usage(stdout);
    return 0;
  }
  Args a;
  for (const Sub& s : subcommands())
    if (name == s.name) a.sub = &s;
  if (!a.sub) {
    std::fprintf(stderr, "grasplab learn: unknown subcommand '%s'\n\n", name.c_str());
    usage(stderr);
    return 2;
  }
  bool help = false;
  if (!parse(argc, argv, a, help)) return 2;
  if (help) {
    std::printf("usage: grasplab learn %s [options]\n%s\n\n%s", a.sub->name, a.sub->summary,
                a.sub->flags);
    return 0;
  }
  if (name == "generate") return cmd_generate(a);
  if (name == "pairs") return cmd_pairs(a);
  if (name == "train-tree") return cmd_train_tree(a);
  if (name == "build-models") return cmd_build_models(a);
  if (name == "recognise") return cmd_recognise(a);
  if (name == "register") return cmd_register(a);
  if (name == "import") return cmd_import(a);
  if (name == "export-models") return cmd_export_models(a);
  if (name == "train-grasps") return cmd_train_grasps(a);
  if (name == "evaluate") return cmd_evaluate(a);
  return cmd_runs(a);
}

}  // namespace grasplab::cli
