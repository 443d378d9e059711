// `grasplab learn` on files: the subcommands a researcher uses with clouds
// from outside grasplab (docs/import.md).
//   grasplab learn register A.pcd B.pcd [--json] [--out merged.pcd] [--tree F | --db DB]
//   grasplab learn recognise --db DB (--cloud F.pcd ... | F.pcd ... | --clouds DIR) [--json]
//   grasplab learn import --db DB --study ID|NAME DIR
//   grasplab learn export-models --db DB --out DIR
// Frames: clouds and poses in base_link unless a file says otherwise;
// model clouds and model grasps in the model's frame ("model").
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cli_learn_internal.hpp"
#include "grasplab/core/eigen.hpp"
#include "grasplab/core/pcd.hpp"
#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/decision_tree.hpp"
#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/recognition.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/demonstration_import.hpp"
#include "grasplab/trials/learning_runs.hpp"

namespace grasplab::cli::learn {
namespace {

using Json = nlohmann::json;
namespace fs = std::filesystem;

constexpr std::size_t kMaxDirFiles = 10000;

// ---- poses as JSON: {position {x,y,z} m, orientation {w,x,y,z}, frame, matrix [16] row-major}

Json pose_json(const Eigen::Isometry3d& t, const std::string& frame) {
  const Eigen::Vector3d p = t.translation();
  const Eigen::Quaterniond q(t.rotation());
  Json m = Json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m.push_back(t.matrix()(r, c));
  return Json{{"position", {{"x", p.x()}, {"y", p.y()}, {"z", p.z()}}},
              {"orientation", {{"w", q.w()}, {"x", q.x()}, {"y", q.y()}, {"z", q.z()}}},
              {"frame", frame},
              {"matrix", m}};
}

Json metrics_json(const learning::MergeMetrics& m) {
  Json j = Json::object();
  const auto v = m.to_vector();
  for (std::size_t i = 0; i < v.size(); ++i) j[learning::MergeMetrics::names()[i]] = v[i];
  return j;
}

// The clusters of a labelled cloud, by label value (ascending).
std::map<std::uint32_t, PointCloud> split_clusters(const trials::LoadedPcd& l) {
  std::map<std::uint32_t, PointCloud> out;
  for (std::size_t i = 0; i < l.cloud.size(); ++i) {
    PointCloud& c = out[l.labels[i]];
    c.frame = l.cloud.frame;
    c.points.push_back(l.cloud.points[i]);
  }
  return out;
}

Status write_file(const std::string& path, const std::string& data) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(data.data(), static_cast<std::streamsize>(data.size()));
  f.close();
  if (!f) return make_error("io_error", "cannot write '" + path + "'", path);
  return ok_status();
}

double yaw_degrees(const Eigen::Isometry3d& t) {
  const Eigen::Matrix3d r = t.rotation();
  return std::atan2(r(1, 0), r(0, 0)) * 180.0 / M_PI;
}

void print_pose_text(const char* indent, const Eigen::Isometry3d& t) {
  const Eigen::Vector3d p = t.translation();
  const Eigen::Quaterniond q(t.rotation());
  std::printf("%sposition (%.4f, %.4f, %.4f) m, quaternion w x y z (%.4f, %.4f, %.4f, %.4f)\n",
              indent, p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z());
}

}  // namespace

// ============================================================== register
int cmd_register(const Args& a) {
  if (a.positional.size() != 2) {
    std::fprintf(stderr, "grasplab learn register: two cloud files needed: A.pcd B.pcd\n");
    return 2;
  }
  if (a.values.count("--tree") && a.values.count("--db")) {
    std::fprintf(stderr, "grasplab learn register: give --tree or --db, not both\n");
    return 2;
  }
  learning::RegistrationParams rp;
  if (auto it = a.values.find("--mode"); it != a.values.end()) {
    if (it->second == "4dof")
      rp.mode = learning::DofMode::kGravity4Dof;
    else if (it->second == "6dof")
      rp.mode = learning::DofMode::kFull6Dof;
    else if (it->second != "auto") {
      std::fprintf(stderr, "grasplab learn register: --mode must be 4dof, 6dof or auto\n");
      return 2;
    }
  }
  if (!integer(a, "--seed", 0, 9.2e18, rp.seed)) return 2;
  const bool json = a.has("--json");
  PointCloud clouds[2];
  learning::PreparedCloud prepared[2];
  for (int i = 0; i < 2; ++i) {
    const std::string& path = a.positional[static_cast<std::size_t>(i)];
    auto l = trials::load_pcd_file(path);
    if (!l) {
      std::fprintf(stderr, "grasplab learn register: %s\n", l.error().to_string().c_str());
      return 2;
    }
    if (!l->labels.empty() && trials::distinct_labels(*l) > 1) {
      std::fprintf(stderr,
                   "grasplab learn register: %s has %zu clusters (field 'label'); register one "
                   "segmented object per file\n",
                   path.c_str(), trials::distinct_labels(*l));
      return 2;
    }
    auto p = learning::prepare_cloud(l->cloud);
    if (!p) {
      std::fprintf(stderr, "grasplab learn register: %s: %s\n", path.c_str(),
                   p.error().to_string().c_str());
      return 2;
    }
    clouds[i] = std::move(l->cloud);
    prepared[i] = std::move(p.value());
  }

  // the merge decision: a tree file, the database's newest tree, or the threshold rule
  learning::MergeDecision decide;
  std::string source;
  if (auto it = a.values.find("--tree"); it != a.values.end()) {
    auto text = read_file(it->second, 64u * 1024 * 1024);
    if (!text) {
      std::fprintf(stderr, "grasplab learn register: --tree: %s\n",
                   text.error().to_string().c_str());
      return 2;
    }
    // a tree JSON (DecisionTree::to_json) or a train_merge_tree run report {tree: "..."}
    std::string tree_json = *text;
    const Json j = Json::parse(*text, nullptr, false);
    if (!j.is_discarded() && j.is_object() && j.contains("tree") && j["tree"].is_string())
      tree_json = j["tree"].get<std::string>();
    auto tree = learning::DecisionTree::from_json(tree_json);
    if (!tree) {
      std::fprintf(stderr, "grasplab learn register: --tree %s: not a merge tree: %s\n",
                   it->second.c_str(), tree.error().to_string().c_str());
      return 2;
    }
    learning::MergeClassifier c;
    c.tree = std::move(tree.value());
    decide = learning::tree_decision(c);
    source = "tree from " + it->second;
  } else if (a.values.count("--db")) {
    int code = 0;
    auto store = open_db(a, false, code);
    if (!store) return code;
    auto d = trials::load_merge_decision(*store);
    if (!d) return fail(a, d.error());
    decide = d->decide;
    source = d->classifier ? d->source + " of " + a.values.at("--db")
                           : "threshold rule (" + a.values.at("--db") + " has no trained tree)";
  } else {
    decide = learning::threshold_decision();
    source = "threshold rule (no --tree or --db given)";
  }

  auto reg = learning::register_clouds(prepared[0], prepared[1], rp);
  if (!reg) return fail(a, reg.error());
  const learning::MergeMetrics mm =
      learning::compute_merge_metrics(prepared[0], prepared[1], reg->target_to_base);
  const bool merge = reg->ok && decide(mm, *reg);

  if (auto it = a.values.find("--out"); it != a.values.end()) {
    if (!reg->ok) {
      std::fprintf(stderr, "grasplab learn register: --out: no transform was found (%s)\n",
                   learning::to_string(reg->reason).c_str());
      return 1;
    }
    const PointCloud merged =
        learning::merge_clouds(clouds[0], clouds[1], reg->target_to_base, 0.003);
    if (Status s = write_file(it->second, encode_pcd_binary(merged)); !s) return fail(a, s.error());
  }

  if (json) {
    Json j;
    j["base"] = a.positional[0];
    j["target"] = a.positional[1];
    j["base_points"] = clouds[0].size();
    j["target_points"] = clouds[1].size();
    j["ok"] = reg->ok;
    j["target_to_base"] = pose_json(reg->target_to_base, clouds[0].frame);
    j["fitness"] = reg->fitness;
    j["inlier_rmse"] = reg->inlier_rmse;
    j["stop_reason"] = learning::to_string(reg->reason);
    j["icp_iterations"] = reg->iterations;
    j["ransac_inliers"] = reg->ransac_inliers;
    j["used_6dof"] = reg->used_6dof;
    j["metrics"] = metrics_json(mm);
    j["decision"] = {{"merge", merge}, {"source", source}};
    if (a.values.count("--out")) j["merged_cloud"] = a.values.at("--out");
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("registered %s (%zu points) onto %s (%zu points): %s\n", a.positional[1].c_str(),
              clouds[1].size(), a.positional[0].c_str(), clouds[0].size(),
              reg->ok ? "transform found" : "no transform found");
  std::printf("transform target -> base (%s frame), p_base = M p_target:\n",
              clouds[0].frame.c_str());
  for (int r = 0; r < 4; ++r)
    std::printf("  %9.5f %9.5f %9.5f %9.5f\n", reg->target_to_base.matrix()(r, 0),
                reg->target_to_base.matrix()(r, 1), reg->target_to_base.matrix()(r, 2),
                reg->target_to_base.matrix()(r, 3));
  print_pose_text("  ", reg->target_to_base);
  std::printf("fitness %.3f, inlier RMSE %.2f mm, %d ICP iterations, stop: %s, %s search\n",
              reg->fitness, 1000 * reg->inlier_rmse, reg->iterations,
              learning::to_string(reg->reason).c_str(), reg->used_6dof ? "6-DOF" : "4-DOF");
  std::printf("merge metrics:\n");
  const auto v = mm.to_vector();
  for (std::size_t i = 0; i < v.size(); ++i)
    std::printf("  %-16s %.5g\n", learning::MergeMetrics::names()[i], v[i]);
  std::printf("verdict: %s (%s)\n", merge ? "merge" : "do not merge", source.c_str());
  if (a.values.count("--out"))
    std::printf("wrote %s (merged cloud, %s frame)\n", a.values.at("--out").c_str(),
                clouds[0].frame.c_str());
  return 0;
}

// ============================================================== recognise
int cmd_recognise(const Args& a) {
  learning::RecognitionParams rp;
  std::size_t min_points = 50;
  if (!number(a, "--alpha", 0, 1, rp.alpha) ||
      !number(a, "--unknown-threshold", 0, 1, rp.unknown_threshold) ||
      !integer(a, "--min-points", 1, 100000, min_points))
    return 2;
  if (a.has("--all-candidates")) rp.accept_error = 0;
  std::vector<std::string> files;
  if (auto it = a.all.find("--cloud"); it != a.all.end()) files = it->second;
  files.insert(files.end(), a.positional.begin(), a.positional.end());
  if (auto it = a.values.find("--clouds"); it != a.values.end()) {
    auto listed = trials::pcd_files(it->second, kMaxDirFiles);
    if (!listed) {
      std::fprintf(stderr, "grasplab learn recognise: --clouds: %s\n",
                   listed.error().to_string().c_str());
      return 2;
    }
    if (listed->empty()) {
      std::fprintf(stderr, "grasplab learn recognise: --clouds: no .pcd files in '%s'\n",
                   it->second.c_str());
      return 2;
    }
    files.insert(files.end(), listed->begin(), listed->end());
  }
  if (files.empty()) {
    std::fprintf(stderr,
                 "grasplab learn recognise: --cloud FILE.pcd (or file arguments, or --clouds "
                 "DIR) is required\n");
    return 2;
  }
  if (files.size() > kMaxDirFiles) {
    std::fprintf(stderr, "grasplab learn recognise: at most %zu clouds per run\n", kMaxDirFiles);
    return 2;
  }
  // every file is checked before the models are prepared: a typo costs nothing
  for (const std::string& f : files) {
    auto l = trials::load_pcd_file(f);
    if (!l) {
      std::fprintf(stderr, "grasplab learn recognise: --cloud: %s\n",
                   l.error().to_string().c_str());
      return 2;
    }
  }
  int code = 0;
  auto store = open_db(a, false, code);
  if (!store) return code;
  auto models = store->models().list_models();
  if (!models) return fail(a, models.error());
  if (models->empty()) {
    std::fprintf(stderr,
                 "grasplab learn recognise: the database has no models; run 'grasplab "
                 "learn build-models' first\n");
    return 1;
  }
  // models are prepared once, for every query of the run
  learning::Recognizer rec(rp);
  for (const auto& s : *models) {
    auto m = learning::load_model(*store, s.id);
    if (!m) return fail(a, m.error());
    if (Status st = rec.add_model(std::move(m.value())); !st)
      std::fprintf(stderr, "grasplab learn recognise: model %lld skipped: %s\n",
                   static_cast<long long>(s.id), st.error().to_string().c_str());
  }
  if (rec.size() == 0) {
    std::fprintf(stderr, "grasplab learn recognise: no model could be prepared\n");
    return 1;
  }
  const bool json = a.has("--json");
  Json results = Json::array();
  int refused = 0, known = 0, unknown = 0;
  for (const std::string& f : files) {
    auto l = trials::load_pcd_file(f);
    if (!l) return fail(a, l.error());  // changed since the check
    std::vector<std::pair<std::optional<std::uint32_t>, PointCloud>> queries;
    if (l->labels.empty()) {
      queries.emplace_back(std::nullopt, std::move(l->cloud));
    } else {
      for (auto& [label, c] : split_clusters(*l)) queries.emplace_back(label, std::move(c));
    }
    for (auto& [cluster, cloud] : queries) {
      Json r;
      r["file"] = f;
      r["cluster"] = cluster ? Json(*cluster) : Json(nullptr);
      r["points"] = cloud.size();
      const std::string where =
          f + (cluster ? " cluster " + std::to_string(*cluster) : std::string());
      std::string refusal;
      Result<learning::Recognition> res = make_error("invalid_argument", "not run");
      if (cloud.size() < min_points) {
        refusal = "only " + std::to_string(cloud.size()) + " points (fewer than --min-points " +
                  std::to_string(min_points) + "): too small to recognise";
      } else {
        res = rec.recognise(cloud);
        if (!res) refusal = res.error().to_string();
      }
      if (!refusal.empty()) {
        ++refused;
        r["status"] = "refused";
        r["reason"] = refusal;
        if (!json) std::printf("%s: not recognised: %s\n", where.c_str(), refusal.c_str());
        results.push_back(std::move(r));
        continue;
      }
      const learning::Recognition& g = *res;
      if (g.known)
        ++known;
      else
        ++unknown;
      r["status"] = g.known ? "recognised" : "unknown";
      r["label"] = g.label;
      r["model_id"] = g.model_id >= 0 ? Json(g.model_id) : Json(nullptr);
      r["error"] = g.error;
      r["unknown_threshold"] = rp.unknown_threshold;
      r["candidates"] = g.candidates;
      r["six_dof_pass"] = g.six_dof_pass;
      if (g.model_id >= 0) {
        r["metrics"] = metrics_json(g.metrics);
        r["model_to_scene"] = pose_json(g.model_to_scene, cloud.frame);
      }
      Json ranked = Json::array();
      for (const auto& s : g.ranked)
        ranked.push_back({{"model_id", s.model_id}, {"label", s.label}, {"error", s.error}});
      r["ranked"] = ranked;
      Json grasps = Json::array();
      for (const learning::ModelGrasp& m : g.grasps)
        grasps.push_back({{"pose", pose_json(m.pose_in_model, cloud.frame)},
                          {"attempts", m.attempts},
                          {"successes", m.successes},
                          {"probability", m.probability()}});
      r["grasps"] = grasps;
      if (!json) {
        if (g.model_id < 0) {
          std::printf("%s: unknown (no candidate model could be registered; %zu proposed)\n",
                      where.c_str(), g.candidates);
        } else {
          std::printf("%s: %s%s (model %lld), error %.3f%s, %zu candidates registered\n",
                      where.c_str(), g.known ? "" : "unknown - nearest ",
                      g.known ? g.label.c_str() : g.ranked.front().label.c_str(),
                      static_cast<long long>(g.model_id), g.error,
                      g.known ? "" : " (above --unknown-threshold)", g.candidates);
          std::printf("  model pose in %s (model frame -> scene), yaw %.1f deg:\n",
                      cloud.frame.c_str(), yaw_degrees(g.model_to_scene));
          print_pose_text("    ", g.model_to_scene);
          for (std::size_t k = 1; k < g.ranked.size(); ++k)
            std::printf("  runner-up %zu: %s (model %lld), error %.3f\n", k,
                        g.ranked[k].label.c_str(), static_cast<long long>(g.ranked[k].model_id),
                        g.ranked[k].error);
          for (std::size_t i = 0; i < g.grasps.size(); ++i) {
            const Eigen::Vector3d p = g.grasps[i].pose_in_model.translation();
            std::printf("  grasp %zu at (%.3f, %.3f, %.3f) m, success %d/%d\n", i + 1, p.x(), p.y(),
                        p.z(), g.grasps[i].successes, g.grasps[i].attempts);
          }
        }
      }
      results.push_back(std::move(r));
    }
  }
  if (json) {
    Json j{{"models", rec.size()},
           {"results", results},
           {"recognised", known},
           {"unknown", unknown},
           {"refused", refused}};
    std::printf("%s\n", j.dump(2).c_str());
  } else if (results.size() > 1) {
    std::printf("%zu queries: %d recognised, %d unknown, %d refused\n", results.size(), known,
                unknown, refused);
  }
  return refused > 0 ? 1 : 0;
}

// ================================================================= import
int cmd_import(const Args& a) {
  if (a.positional.size() != 1) {
    std::fprintf(stderr, "grasplab learn import: the folder to import is required (DIR)\n");
    return 2;
  }
  auto sit = a.values.find("--study");
  if (sit == a.values.end() || sit->second.empty()) {
    std::fprintf(stderr, "grasplab learn import: --study ID|NAME is required\n");
    return 2;
  }
  trials::ImportOptions o;
  o.study = sit->second;
  o.skip_bad = a.has("--skip-bad");
  o.dry_run = a.has("--dry-run");
  if (!integer(a, "--max-files", 1, 100000, o.max_files)) return 2;
  const std::string dir = a.positional[0];
  o.source = fs::path(dir).filename().string();
  o.now_ms = now_ms();
  std::unique_ptr<storage::Store> store;
  if (!o.dry_run) {
    // the folder is checked before the database is opened (or created)
    auto files = trials::pcd_files(dir, o.max_files);
    if (files && !files->empty()) {
      int code = 0;
      store = open_db(a, true, code);
      if (!store) return code;
    }
  }
  auto r = trials::import_demonstrations(store.get(), dir, o);
  if (!r) {
    std::fprintf(stderr, "grasplab learn import: %s\n", r.error().to_string().c_str());
    return r.error().code == "invalid_argument" || r.error().code == "not_found" ||
                   r.error().code == "out_of_range"
               ? 2
               : 1;
  }
  for (const auto& [f, why] : r->rejected)
    std::fprintf(stderr, "grasplab learn import: rejected %s: %s\n", f.c_str(), why.c_str());
  if (o.dry_run) {
    std::printf("dry run: %zu demonstrations would be imported, %zu rejected\n", r->would_import,
                r->rejected.size());
    return r->rejected.empty() ? 0 : 1;
  }
  if (!r->stored) {
    if (!r->rejected.empty() && !o.skip_bad)
      std::printf(
          "imported 0, rejected %zu of %zu files (nothing imported; fix them or use "
          "--skip-bad)\n",
          r->rejected.size(), r->files);
    else
      std::printf("imported 0, rejected %zu\n", r->rejected.size());
    return 1;
  }
  std::printf("imported %zu, rejected %zu, into study %lld \"%s\"\n", r->imported,
              r->rejected.size(), static_cast<long long>(r->study_id), r->study_name.c_str());
  for (const auto& [label, n] : r->per_label) std::printf("  %-20s %d\n", label.c_str(), n);
  return r->rejected.empty() ? 0 : 1;
}

// ========================================================== export-models
int cmd_export_models(const Args& a) {
  auto oit = a.values.find("--out");
  if (oit == a.values.end()) {
    std::fprintf(stderr, "grasplab learn export-models: --out DIR is required\n");
    return 2;
  }
  int code = 0;
  auto store = open_db(a, false, code);
  if (!store) return code;
  auto models = store->models().list_models();
  if (!models) return fail(a, models.error());
  std::error_code ec;
  fs::create_directories(oit->second, ec);
  if (ec || !fs::is_directory(oit->second, ec)) {
    std::fprintf(stderr, "grasplab learn export-models: --out: cannot create '%s'\n",
                 oit->second.c_str());
    return 2;
  }
  const std::optional<std::string> only =
      a.values.count("--label") ? std::optional<std::string>(a.values.at("--label")) : std::nullopt;
  Json index = Json::array();
  std::size_t grasps_total = 0;
  for (const storage::ObjectModelSummary& s : *models) {
    if (only && s.label != *only) continue;
    auto m = learning::load_model(*store, s.id);
    if (!m) return fail(a, m.error());
    auto stored = store->models().list_grasps(s.id);
    if (!stored) return fail(a, stored.error());
    const std::string base = "model_" + std::to_string(s.id);
    PointCloud cloud = m->cloud;
    cloud.frame = "model";
    if (Status st = write_file((fs::path(oit->second) / (base + ".pcd")).string(),
                               encode_pcd_binary(cloud));
        !st)
      return fail(a, st.error());
    Json views = Json::array();
    for (std::size_t i = 0; i < m->member_views.size(); ++i)
      views.push_back(
          {{"demonstration_id", m->member_views[i]},
           {"view_to_model", i < m->view_to_model.size() ? pose_json(m->view_to_model[i], "model")
                                                         : Json(nullptr)}});
    Json grasps = Json::array();
    for (const storage::ModelGrasp& g : *stored) {
      grasps.push_back(
          {{"id", g.id},
           {"pose", pose_json(to_isometry(g.pose), "model")},
           {"arm", std::string(storage::to_string(g.arm))},
           {"attempts", g.attempts},
           {"successes", g.successes},
           {"probability", g.attempts > 0
                               ? static_cast<double>(g.successes) / static_cast<double>(g.attempts)
                               : 0.0},
           {"source_demonstration_id",
            g.source_demonstration_id ? Json(*g.source_demonstration_id) : Json(nullptr)}});
    }
    grasps_total += stored->size();
    Json j{{"id", s.id},
           {"label", s.label},
           {"frame", "model"},
           {"cloud", base + ".pcd"},
           {"points", cloud.size()},
           {"member_views", views},
           {"grasps", grasps},
           {"created_at_ms", s.created_at_ms},
           {"updated_at_ms", s.updated_at_ms}};
    if (Status st =
            write_file((fs::path(oit->second) / (base + ".json")).string(), j.dump(2) + "\n");
        !st)
      return fail(a, st.error());
    index.push_back({{"id", s.id},
                     {"label", s.label},
                     {"cloud", base + ".pcd"},
                     {"description", base + ".json"},
                     {"grasps", stored->size()}});
  }
  if (index.empty()) {
    std::fprintf(stderr, "grasplab learn export-models: no models%s in the database\n",
                 only ? (" with label '" + *only + "'").c_str() : "");
    return 1;
  }
  Json all{{"models", index},
           {"frames",
            "each model's cloud and grasps are in its own frame 'model' (metres); "
            "a recognised model's pose maps it into base_link"}};
  if (Status st = write_file((fs::path(oit->second) / "models.json").string(), all.dump(2) + "\n");
      !st)
    return fail(a, st.error());
  std::printf("exported %zu models (%zu grasps) to %s\n", index.size(), grasps_total,
              oit->second.c_str());
  return 0;
}

}  // namespace grasplab::cli::learn
