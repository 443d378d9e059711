// Algorithm 1: graph-based model construction.
#include "grasplab/learning/model_builder.hpp"

#include <algorithm>
#include <chrono>
#include <map>
#include <random>
#include <set>

#include "prepared_data.hpp"

namespace grasplab::learning {
namespace {

struct Edge {
  std::size_t base;    // node index
  std::size_t target;  // node index
  Eigen::Isometry3d target_to_base;
};

struct Graph {
  const MergeDecision& decide;
  const BuildParams& params;
  BuildStats& stats;
  std::vector<ObjectModel> nodes;
  std::vector<bool> alive;
  std::vector<Edge> edges;

  // registers b onto a (or a onto b: the larger node is the base)
  void test_pair(std::size_t a, std::size_t b) {
    if (nodes[a].prepared.size() < nodes[b].prepared.size()) std::swap(a, b);
    auto reg = register_clouds(nodes[a].prepared, nodes[b].prepared, params.registration);
    ++stats.registrations;
    if (!reg.ok() || !reg->ok) return;
    // both nodes rest on the same table (base_link of their views): a merge
    // that puts target points inside it is physically impossible
    if (detail::lowest_moved_z(nodes[b].prepared.data().xyz, reg->target_to_base) <
        nodes[a].prepared.bounds().min().z() - params.max_below_support) {
      ++stats.implausible;
      return;
    }
    const MergeMetrics m = compute_merge_metrics(nodes[a].prepared, nodes[b].prepared,
                                                 reg->target_to_base, params.delta);
    if (!decide(m, *reg)) return;
    ++stats.edges_accepted;
    edges.push_back({a, b, reg->target_to_base});
  }

  Status merge(const Edge& e) {
    ObjectModel& base = nodes[e.base];
    ObjectModel& tgt = nodes[e.target];
    ObjectModel merged;
    merged.id = base.id;
    merged.label = base.label;
    merged.cloud = merge_clouds(base.cloud, tgt.cloud, e.target_to_base, params.merged_voxel);
    merged.member_views = base.member_views;
    merged.view_to_model = base.view_to_model;
    merged.grasps = base.grasps;
    for (std::size_t i = 0; i < tgt.member_views.size(); ++i) {
      merged.member_views.push_back(tgt.member_views[i]);
      merged.view_to_model.push_back(e.target_to_base * tgt.view_to_model[i]);
    }
    for (ModelGrasp g : tgt.grasps) {
      g.pose_in_model = e.target_to_base * g.pose_in_model;
      merged.grasps.push_back(std::move(g));
    }
    auto prep = prepare_cloud(merged.cloud, params.prepare);
    if (!prep.ok()) return prep.error();
    merged.prepared = std::move(*prep);
    alive[e.base] = false;
    alive[e.target] = false;
    nodes.push_back(std::move(merged));
    alive.push_back(true);
    ++stats.merges;
    return ok_status();
  }

  Status run(std::mt19937_64& rng) {
    for (std::size_t i = 0; i < nodes.size(); ++i)
      for (std::size_t j = i + 1; j < nodes.size(); ++j) test_pair(i, j);
    while (!edges.empty()) {
      std::uniform_int_distribution<std::size_t> pick(0, edges.size() - 1);
      const Edge e = edges[pick(rng)];
      if (auto s = merge(e); !s) return s;
      edges.erase(std::remove_if(edges.begin(), edges.end(),
                                 [&](const Edge& x) {
                                   return x.base == e.base || x.base == e.target ||
                                          x.target == e.base || x.target == e.target;
                                 }),
                  edges.end());
      const std::size_t fresh = nodes.size() - 1;
      for (std::size_t i = 0; i < fresh; ++i)
        if (alive[i]) test_pair(fresh, i);
    }
    return ok_status();
  }
};

Status check_params(const BuildParams& p) {
  if (!(p.delta > 0 && p.delta <= 1))
    return make_error("invalid_argument", "delta must be in (0, 1] m", "delta");
  if (!(p.merged_voxel >= 0.001 && p.merged_voxel <= 0.1))
    return make_error("invalid_argument", "merged_voxel must be in [0.001, 0.1] m", "merged_voxel");
  return ok_status();
}

Result<std::vector<ObjectModel>> run_graphs(std::vector<ObjectModel> nodes,
                                            const MergeDecision& decide, const BuildParams& params,
                                            BuildStats* stats) {
  BuildStats local;
  BuildStats& st = stats ? *stats : local;
  const auto t0 = std::chrono::steady_clock::now();
  std::mt19937_64 rng(params.seed);
  // group nodes per label (or one group)
  std::map<std::string, std::vector<ObjectModel>> groups;
  for (auto& n : nodes) groups[params.per_label ? n.label : std::string()].push_back(std::move(n));
  std::vector<ObjectModel> out;
  for (auto& [label, group] : groups) {
    Graph g{decide, params, st, std::move(group), {}, {}};
    g.alive.assign(g.nodes.size(), true);
    if (auto s = g.run(rng); !s) return s.error();
    for (std::size_t i = 0; i < g.nodes.size(); ++i)
      if (g.alive[i]) out.push_back(std::move(g.nodes[i]));
  }
  // label of a model over the whole data set: most frequent member label is
  // kept from the base node (views of one label merge first in practice)
  std::sort(out.begin(), out.end(),
            [](const ObjectModel& a, const ObjectModel& b) { return a.id < b.id; });
  st.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace

MergeDecision threshold_decision(double min_overlap, double max_distance, double max_colour) {
  return [=](const MergeMetrics& m, const RegistrationResult& r) {
    return r.ok && m.overlap >= min_overlap && m.distance_error <= max_distance &&
           m.colour_error <= max_colour;
  };
}

MergeDecision tree_decision(const MergeClassifier& classifier) {
  auto c = std::make_shared<MergeClassifier>(classifier);
  return [c](const MergeMetrics& m, const RegistrationResult& r) { return r.ok && c->accept(m); };
}

Result<std::vector<ObjectModel>> build_models(const std::vector<View>& views,
                                              const MergeDecision& decide,
                                              const BuildParams& params, BuildStats* stats,
                                              std::vector<std::int64_t>* skipped) {
  return add_views({}, views, decide, params, stats, skipped);
}

Result<std::vector<ObjectModel>> add_views(std::vector<ObjectModel> models,
                                           const std::vector<View>& views,
                                           const MergeDecision& decide, const BuildParams& params,
                                           BuildStats* stats, std::vector<std::int64_t>* skipped) {
  if (auto s = check_params(params); !s) return s.error();
  if (!decide) return make_error("invalid_argument", "merge decision is empty", "decide");
  std::set<std::int64_t> ids;
  std::int64_t next_id = params.first_model_id;
  for (auto& m : models) {
    for (auto v : m.member_views) ids.insert(v);
    next_id = std::max(next_id, m.id + 1);
    if (!m.prepared.valid()) {
      auto p = prepare_cloud(m.cloud, params.prepare);
      if (!p.ok()) return p.error();
      m.prepared = std::move(*p);
    }
  }
  for (const auto& v : views) {
    if (!ids.insert(v.id).second)
      return make_error("invalid_argument", "duplicate view id " + std::to_string(v.id), "views");
    auto p = prepare_cloud(v.cloud, params.prepare);
    if (!p.ok()) {
      if (skipped) skipped->push_back(v.id);
      continue;
    }
    ObjectModel m;
    m.id = next_id++;
    m.label = v.label;
    m.cloud = v.cloud;
    m.member_views = {v.id};
    m.view_to_model = {Eigen::Isometry3d::Identity()};
    for (const auto& g : v.grasps) {
      ModelGrasp mg;
      mg.pose_in_model = g;
      mg.source_view = v.id;
      m.grasps.push_back(mg);
    }
    m.prepared = std::move(*p);
    models.push_back(std::move(m));
  }
  return run_graphs(std::move(models), decide, params, stats);
}

SplitModels split_outlier_models(std::vector<ObjectModel> models, const OutlierParams& p) {
  std::map<std::string, std::size_t> views, largest;
  for (const ObjectModel& m : models) {
    views[m.label] += m.member_views.size();
    largest[m.label] = std::max(largest[m.label], m.member_views.size());
  }
  SplitModels out;
  for (ObjectModel& m : models) {
    const std::size_t n = m.member_views.size(), total = views[m.label];
    const bool outlier = total >= p.min_label_views && n < largest[m.label] &&
                         static_cast<double>(n) < p.min_share * static_cast<double>(total);
    (outlier ? out.outliers : out.kept).push_back(std::move(m));
  }
  return out;
}

PoseError merge_pose_error(const PreparedCloud& target, const Eigen::Isometry3d& estimate,
                           const Eigen::Isometry3d& base_object,
                           const Eigen::Isometry3d& target_object, const ObjectSymmetry& symmetry) {
  return pair_pose_error(estimate, base_object, target_object, symmetry, target.centroid());
}

bool merge_matches_truth(const PreparedCloud& target, const Eigen::Isometry3d& estimate,
                         const Eigen::Isometry3d& base_object,
                         const Eigen::Isometry3d& target_object, const ObjectSymmetry& symmetry,
                         const TruthTolerance& tol) {
  if (!target.valid()) return false;
  return merge_pose_error(target, estimate, base_object, target_object, symmetry).within(tol);
}

}  // namespace grasplab::learning
