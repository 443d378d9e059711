// Storage integration (the only file of learning/ that includes storage/).
#include "grasplab/learning/dataset.hpp"

#include <nlohmann/json.hpp>

#include "grasplab/core/eigen.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::learning {
namespace {

nlohmann::json iso_json(const Eigen::Isometry3d& t) {
  const Pose p = to_pose(t, "model");
  return {{"position", {p.position.x, p.position.y, p.position.z}},
          {"orientation", {p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z}}};
}

Eigen::Isometry3d json_iso(const nlohmann::json& j) {
  Pose p;
  const auto pos = j.at("position").get<std::vector<double>>();
  const auto q = j.at("orientation").get<std::vector<double>>();
  if (pos.size() != 3 || q.size() != 4) throw std::runtime_error("bad pose");
  p.position = {pos[0], pos[1], pos[2]};
  p.orientation = {q[0], q[1], q[2], q[3]};
  return to_isometry(p);
}

}  // namespace

Result<LoadedDemonstrations> load_demonstrations(storage::Store& store, const LoadFilter& filter) {
  LoadedDemonstrations out;
  storage::DemonstrationFilter f;
  f.study_id = filter.study_id;
  f.label = filter.label;
  f.limit = 500;
  while (out.views.size() < filter.max_views) {
    auto page = store.demonstrations().list(f);
    if (!page.ok()) return page.error();
    if (page->empty()) break;
    for (const auto& s : *page) {
      f.after_id = std::max(f.after_id, s.id);
      if (!s.label || s.label->empty()) {
        ++out.unlabelled;
        continue;
      }
      auto d = store.demonstrations().get(s.id);
      if (!d.ok()) return d.error();
      View v;
      v.id = s.id;
      v.label = *s.label;
      v.cloud = std::move(d->cloud);
      v.grasps = {to_isometry(s.gripper_pose)};
      auto gt = store.demonstrations().ground_truth(s.id);
      if (gt.ok()) {
        out.with_truth.push_back({v, to_isometry(gt->object_pose), gt->object_name, {}});
      } else if (gt.error().code != "not_found") {
        return gt.error();
      }
      out.views.push_back(std::move(v));
      if (out.views.size() >= filter.max_views) break;
    }
  }
  return out;
}

Result<std::vector<std::int64_t>> store_models(storage::Store& store,
                                               const std::vector<ObjectModel>& models,
                                               std::optional<std::int64_t> run_id,
                                               std::int64_t now_ms) {
  std::vector<std::int64_t> ids;
  auto st = store.transaction([&]() -> Status {
    for (const auto& m : models) {
      nlohmann::json meta;
      meta["member_views"] = m.member_views;
      meta["view_to_model"] = nlohmann::json::array();
      for (const auto& t : m.view_to_model) meta["view_to_model"].push_back(iso_json(t));
      storage::NewObjectModel nm;
      nm.label = m.label;
      nm.cloud = m.cloud;
      nm.cloud.frame = "model";
      nm.parent_run_id = run_id;
      nm.metadata_json = meta.dump();
      nm.created_at_ms = now_ms;
      auto created = store.models().create_model(nm);
      if (!created.ok()) return created.error();
      ids.push_back(created->summary.id);
      for (const auto& g : m.grasps) {
        storage::NewModelGrasp ng;
        ng.model_id = created->summary.id;
        ng.pose = to_pose(g.pose_in_model, "model");
        ng.attempts = g.attempts;
        ng.successes = g.successes;
        if (g.source_view >= 0) ng.source_demonstration_id = g.source_view;
        auto added = store.models().add_grasp(ng);
        if (!added.ok()) return added.error();
      }
    }
    return ok_status();
  });
  if (!st.ok()) return st.error();
  return ids;
}

Result<ObjectModel> load_model(storage::Store& store, std::int64_t model_id) {
  auto m = store.models().get_model(model_id);
  if (!m.ok()) return m.error();
  ObjectModel out;
  out.id = m->summary.id;
  out.label = m->summary.label;
  out.cloud = m->cloud;
  try {
    const auto meta = nlohmann::json::parse(m->summary.metadata_json);
    if (meta.contains("member_views"))
      out.member_views = meta.at("member_views").get<std::vector<std::int64_t>>();
    if (meta.contains("view_to_model"))
      for (const auto& t : meta.at("view_to_model")) out.view_to_model.push_back(json_iso(t));
  } catch (const std::exception& e) {
    return make_error("corrupt", std::string("model metadata: ") + e.what(), "metadata_json");
  }
  auto grasps = store.models().list_grasps(model_id);
  if (!grasps.ok()) return grasps.error();
  for (const auto& g : *grasps) {
    ModelGrasp mg;
    mg.pose_in_model = to_isometry(g.pose);
    mg.attempts = static_cast<int>(g.attempts);
    mg.successes = static_cast<int>(g.successes);
    mg.source_view = g.source_demonstration_id.value_or(-1);
    out.grasps.push_back(std::move(mg));
  }
  return out;
}

Status store_trained_grasps(storage::Store& store, std::int64_t model_id,
                            const std::vector<std::int64_t>& kept_grasp_ids,
                            const std::vector<ModelGrasp>& kept) {
  if (kept_grasp_ids.size() != kept.size())
    return make_error("invalid_argument", "one grasp id per trained grasp needed",
                      "kept_grasp_ids");
  return store.transaction([&]() -> Status {
    auto stored = store.models().list_grasps(model_id);
    if (!stored.ok()) return stored.error();
    for (const auto& g : *stored) {
      auto it = std::find(kept_grasp_ids.begin(), kept_grasp_ids.end(), g.id);
      if (it == kept_grasp_ids.end()) {
        if (auto s = store.models().delete_grasp(g.id); !s) return s;
        continue;
      }
      const auto& k = kept[static_cast<std::size_t>(it - kept_grasp_ids.begin())];
      if (auto s = store.models().set_grasp_counts(g.id, k.attempts, k.successes); !s) return s;
    }
    return ok_status();
  });
}

std::string metrics_to_json(const MergeMetrics& m) {
  nlohmann::json j;
  const auto v = m.to_vector();
  for (std::size_t i = 0; i < MergeMetrics::kCount; ++i) j[MergeMetrics::names()[i]] = v[i];
  return j.dump();
}

Result<MergeMetrics> metrics_from_json(const std::string& text) {
  try {
    const auto j = nlohmann::json::parse(text);
    std::array<double, MergeMetrics::kCount> v{};
    for (std::size_t i = 0; i < MergeMetrics::kCount; ++i) {
      v[i] = j.at(MergeMetrics::names()[i]).get<double>();
      if (!std::isfinite(v[i]))
        return make_error("corrupt", "metric is not finite", MergeMetrics::names()[i]);
    }
    return MergeMetrics::from_vector(v);
  } catch (const std::exception& e) {
    return make_error("corrupt", std::string("merge metrics JSON: ") + e.what(), "metrics_json");
  }
}

Result<std::int64_t> store_merge_pair(storage::Store& store, std::int64_t base_demo,
                                      std::int64_t target_demo, const MergeMetrics& m,
                                      std::optional<bool> correct, bool from_simulation,
                                      std::int64_t now_ms,
                                      const std::optional<Eigen::Isometry3d>& target_to_base) {
  storage::NewMergePair p;
  p.a = {storage::CloudKind::demonstration, base_demo};
  p.b = {storage::CloudKind::demonstration, target_demo};
  p.metrics_json = metrics_to_json(m);
  p.label = !correct ? storage::MergeLabel::unknown
                     : (*correct ? storage::MergeLabel::yes : storage::MergeLabel::no);
  p.source = from_simulation ? storage::LabelSource::simulation : storage::LabelSource::researcher;
  p.created_at_ms = now_ms;
  // demonstration clouds are stored in base_link of their view
  if (target_to_base) p.b_to_a = to_pose(*target_to_base, kBaseFrame);
  auto r = store.models().add_merge_pair(p);
  if (!r.ok()) return r.error();
  return r->id;
}

Result<std::vector<std::pair<MergeMetrics, bool>>> load_labelled_merge_pairs(
    storage::Store& store) {
  std::vector<std::pair<MergeMetrics, bool>> out;
  for (auto label : {storage::MergeLabel::yes, storage::MergeLabel::no}) {
    std::int64_t after = 0;
    while (true) {
      auto page = store.models().list_merge_pairs(label, after, 500);
      if (!page.ok()) return page.error();
      if (page->empty()) break;
      for (const auto& p : *page) {
        after = std::max(after, p.id);
        auto m = metrics_from_json(p.metrics_json);
        if (!m.ok()) return m.error();
        out.emplace_back(*m, label == storage::MergeLabel::yes);
      }
    }
  }
  return out;
}

Result<std::int64_t> store_learning_run(storage::Store& store, const std::string& kind,
                                        const std::string& parameters_json,
                                        const std::string& report_text, std::int64_t now_ms) {
  storage::NewLearningRun r;
  r.kind = kind;
  r.parameters_json = parameters_json;
  r.status = storage::RunStatus::running;
  r.created_at_ms = now_ms;
  auto run = store.runs().create(r);
  if (!run.ok()) return run.error();
  if (auto s = store.runs().finish(run->id, storage::RunStatus::succeeded, now_ms, report_text, {});
      !s)
    return s.error();
  return run->id;
}

}  // namespace grasplab::learning
