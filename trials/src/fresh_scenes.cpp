// Recognition on fresh simulated scenes (fresh_scenes.hpp).
#include "grasplab/trials/fresh_scenes.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <sstream>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/environment.hpp"

namespace grasplab::trials {
namespace {

// CPU time of this thread (ms): the machine is shared, wall time is not a
// figure of the code
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

std::string pct(int n, int d) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f %%", d ? 100.0 * n / d : 0.0);
  return b;
}

}  // namespace

std::map<std::int64_t, ModelTruth> model_truth(const std::vector<learning::ObjectModel>& models,
                                               const std::vector<learning::TruthView>& views) {
  std::map<std::int64_t, const learning::TruthView*> by_id;
  for (const learning::TruthView& v : views) by_id[v.view.id] = &v;
  std::map<std::int64_t, ModelTruth> out;
  for (const learning::ObjectModel& m : models) {
    if (m.member_views.empty() || m.view_to_model.empty()) continue;
    const auto it = by_id.find(m.member_views[0]);
    if (it == by_id.end()) continue;
    // the base view's coordinates are the model frame, moved by its
    // view -> model transform (the identity for a base view)
    out[m.id] = {it->second->object, m.view_to_model[0] * it->second->object_to_base};
  }
  return out;
}

learning::RecognitionParams lab_recognition_params() {
  learning::RecognitionParams p;
  p.workspace =
      Eigen::AlignedBox3d(Eigen::Vector3d(0.2, -0.7, 0.6), Eigen::Vector3d(1.0, 0.7, 1.2));
  return p;
}

Result<FreshSceneResult> evaluate_fresh_scenes(const learning::Recognizer& recognizer,
                                               const std::map<std::int64_t, ModelTruth>& truth,
                                               const FreshSceneParams& p) {
  if (p.objects.empty() || p.objects.size() > 64)
    return make_error("invalid_argument", "fresh scenes need 1 .. 64 objects", "objects");
  if (p.scenes < 1 || p.scenes > 200)
    return make_error("invalid_argument", "scenes must be 1 .. 200", "scenes");
  if (p.per_scene < 1 || p.per_scene > 16)
    return make_error("invalid_argument", "objects per scene must be 1 .. 16", "per_scene");
  FreshSceneResult out;
  std::map<std::string, const sim::ObjectSpec*> spec_of;
  for (const sim::ObjectSpec& o : p.objects) {
    spec_of[o.name] = &o;
    FreshObjectResult& r = out.per_object[o.name];
    r.label = o.label;
    r.symmetry = o.symmetry;
  }
  std::mt19937_64 rng(p.seed);
  for (int k = 0; k < p.scenes; ++k) {
    // a seeded subset when the set is larger than a table holds
    std::vector<sim::ObjectSpec> on_table = p.objects;
    if (on_table.size() > p.per_scene) {
      std::shuffle(on_table.begin(), on_table.end(), rng);
      on_table.resize(p.per_scene);
    }
    sim::EnvironmentConfig cfg;
    cfg.seed = p.seed + static_cast<std::uint64_t>(k);
    cfg.objects = on_table;
    cfg.varied_poses = p.varied_poses;
    auto env = sim::Environment::create(cfg);
    if (!env) return env.error();
    auto clusters = (*env)->segment_objects();
    if (!clusters) return clusters.error();
    ++out.scenes;
    std::map<std::string, Eigen::Isometry3d> pose_of;
    for (const sim::ObjectState& s : (*env)->objects()) {
      if (!s.on_table) continue;
      pose_of[s.name] = to_isometry(s.pose);
      ++out.per_object[s.name].placed;
    }
    for (const sim::ObjectCluster& c : *clusters) {
      if (c.segment.cloud.size() < p.min_cluster_points || c.truth_object.empty()) continue;
      const auto spec = spec_of.find(c.truth_object);
      if (spec == spec_of.end()) continue;
      FreshObjectResult& r = out.per_object[c.truth_object];
      ++out.clusters;
      ++r.clusters;
      if (c.segment.truth_fraction < 0.8) ++out.mixed;
      const double t0 = thread_cpu_ms();
      auto rec = recognizer.recognise(c.segment.cloud);
      out.query_ms.push_back(thread_cpu_ms() - t0);
      if (rec.ok()) {
        out.query_registrations.push_back(rec->registrations);
        out.query_six_dof.push_back(rec->six_dof_pass);
      } else {
        out.query_registrations.push_back(0);
        out.query_six_dof.push_back(false);
      }
      if (rec) out.implausible += rec->implausible;
      if (!rec) {
        ++r.unknown;
        ++out.unknown;
        ++r.confused_with["(" + rec.error().code + ")"];
        continue;
      }
      if (!rec->known) {
        ++r.unknown;
        ++out.unknown;
        ++r.confused_with["unknown"];
        continue;
      }
      if (rec->label != spec->second->label) {
        ++r.confused_with[rec->label];
        continue;
      }
      ++r.right_label;
      ++out.right_label;
      // the pose: only when the model's own truth is this object
      const auto mt = truth.find(rec->model_id);
      const auto pt = pose_of.find(c.truth_object);
      if (mt == truth.end() || mt->second.object != c.truth_object || pt == pose_of.end()) continue;
      const Eigen::Isometry3d estimate = rec->model_to_scene * mt->second.object_in_model;
      const Eigen::Vector3d centroid = to_eigen(c.segment.centroid);
      const PoseError e =
          pose_error(estimate, pt->second, spec->second->symmetry, pt->second.inverse() * centroid);
      r.rotation_deg.push_back(e.rotation * 180 / 3.14159265358979323846);
      r.translation_mm.push_back(e.translation * 1000);
      if (e.within(p.tolerance)) {
        ++r.right_pose;
        ++out.right_pose;
      }
    }
  }
  return out;
}

std::string fresh_scene_table(const FreshSceneResult& r) {
  std::ostringstream o;
  o << "| object | symmetry | clusters | label right | pose right | median error (right label) | "
       "wrong answers |\n|---|---|---|---|---|---|---|\n";
  for (const auto& [name, x] : r.per_object) {
    if (x.clusters == 0 && x.placed == 0) continue;
    char err[64];
    std::snprintf(err, sizeof err, "%.2f° / %.2f mm", median(x.rotation_deg),
                  median(x.translation_mm));
    std::string wrong;
    for (const auto& [label, n] : x.confused_with)
      wrong += (wrong.empty() ? "" : ", ") + std::to_string(n) + "× " + label;
    o << "| " << name << " | " << to_string(x.symmetry.kind) << " | " << x.clusters << " | "
      << pct(x.right_label, x.clusters) << " | " << pct(x.right_pose, x.clusters) << " | "
      << (x.rotation_deg.empty() ? "-" : err) << " | " << (wrong.empty() ? "-" : wrong) << " |\n";
  }
  o << "| **all** | | " << r.clusters << " | **" << pct(r.right_label, r.clusters) << "** | **"
    << pct(r.right_pose, r.clusters) << "** | | " << r.unknown << " unknown, " << r.mixed
    << " mixed clusters |\n";
  return o.str();
}

}  // namespace grasplab::trials
