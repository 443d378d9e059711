// Recognition with an attribute index.
#include "grasplab/learning/recognition.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include "prepared_data.hpp"

namespace grasplab::learning {
namespace {

double recognition_error(const RecognitionParams& p, const MergeMetrics& mm) {
  return p.alpha * std::min(mm.distance_error / p.distance_scale, 1.0) +
         (1 - p.alpha) * std::min(mm.colour_error / p.colour_scale, 1.0);
}

// Share of query points (a stride of them, at most ~max_points) with a model point
// within dist (m) of similar colour (RGB distance < colour_tol), the model
// placed in the scene by model_to_scene.
double colour_agreement(const PreparedCloud::Data& query, const PreparedCloud::Data& model,
                        const Eigen::Isometry3d& model_to_scene, double dist, double colour_tol,
                        Eigen::Index max_points) {
  const Eigen::Isometry3f inv = model_to_scene.inverse().cast<float>();
  const float d2 = static_cast<float>(dist * dist);
  const float c2 = static_cast<float>(colour_tol * colour_tol);
  const Eigen::Index n = query.xyz.cols();
  const Eigen::Index stride = std::max<Eigen::Index>(1, n / max_points);
  int agree = 0, total = 0;
  for (Eigen::Index i = 0; i < n; i += stride, ++total) {
    float sq = 0;
    const int j = model.index.nearest_within(inv * query.xyz.col(i), d2, &sq);
    if (j >= 0 && (model.rgb.col(j) - query.rgb.col(i)).squaredNorm() < c2) ++agree;
  }
  return total > 0 ? static_cast<double>(agree) / total : 0.0;
}

// The colour yaw sweep of RecognitionParams: the best turn of the model about
// the vertical axis through its centre (in the scene), by colour agreement.
Eigen::Isometry3d best_yaw_turn(const PreparedCloud::Data& query, const PreparedCloud::Data& model,
                                const Eigen::Isometry3d& model_to_scene,
                                const RecognitionParams& p) {
  const Eigen::Vector3d c = model_to_scene * model.centroid;
  const double dist = p.registration.fitness_distance;
  const double tol = p.registration.colour_tolerance > 0 ? p.registration.colour_tolerance : 30.0;
  auto turned = [&](double yaw) {
    Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
    turn.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).matrix();
    turn.translation() = c - turn.linear() * c;
    return turn * model_to_scene;
  };
  // coarse pass at 3 steps on ~150 query points, then the steps around the
  // best coarse turn on ~400
  const double coarse = 3 * p.yaw_sweep_step;
  const int steps = static_cast<int>(std::ceil(2 * 3.14159265358979 / coarse));
  double best = -1, best_yaw = 0;
  for (int k = 0; k < steps; ++k) {
    const double a = colour_agreement(query, model, turned(k * coarse), dist, tol, 150);
    if (a > best) best = a, best_yaw = k * coarse;
  }
  best = -1;
  Eigen::Isometry3d best_x = model_to_scene;
  for (int k = -2; k <= 2; ++k) {
    const Eigen::Isometry3d x = turned(best_yaw + k * p.yaw_sweep_step);
    const double a = colour_agreement(query, model, x, dist, tol, 400);
    if (a > best) best = a, best_x = x;
  }
  return best_x;
}

// RecognitionParams' physical checks of a model placed in the scene.
bool plausible(const RecognitionParams& p, const PreparedCloud& q, const ObjectModel& m,
               const Eigen::Isometry3d& model_to_scene) {
  if (!p.reject_implausible) return true;
  const PreparedCloud::Data& md = m.prepared.data();
  if (detail::lowest_moved_z(md.xyz, model_to_scene) < q.bounds().min().z() - p.max_below_support)
    return false;
  if (p.workspace && !p.workspace->contains(model_to_scene * md.centroid)) return false;
  // the scene's up in the model frame against the ups of the member views
  const Eigen::Vector3d up = model_to_scene.linear().transpose() * Eigen::Vector3d::UnitZ();
  if (m.view_to_model.empty()) return up.z() >= std::cos(p.max_tilt);
  for (const Eigen::Isometry3d& v : m.view_to_model)
    if ((v.linear() * Eigen::Vector3d::UnitZ()).dot(up) >= std::cos(p.max_tilt)) return true;
  return false;
}

std::int64_t cell_key(int x, int y, int z) {
  return (static_cast<std::int64_t>(x) << 42) ^ (static_cast<std::int64_t>(y) << 21) ^ z;
}

}  // namespace

struct Recognizer::Impl {
  RecognitionParams params;
  std::vector<ObjectModel> models;
  std::unordered_map<std::int64_t, std::vector<std::size_t>> grid;

  std::array<int, 3> cell(const Eigen::Vector3d& c) const {
    return {static_cast<int>(std::floor(c.x() / params.colour_radius)),
            static_cast<int>(std::floor(c.y() / params.colour_radius)),
            static_cast<int>(std::floor(c.z() / params.colour_radius))};
  }
};

Recognizer::Recognizer(RecognitionParams params) : impl_(std::make_unique<Impl>()) {
  impl_->params = std::move(params);
  if (!(impl_->params.colour_radius > 1)) impl_->params.colour_radius = 90;
}
Recognizer::~Recognizer() = default;
Recognizer::Recognizer(Recognizer&&) noexcept = default;
Recognizer& Recognizer::operator=(Recognizer&&) noexcept = default;

std::size_t Recognizer::size() const {
  return impl_->models.size();
}
const RecognitionParams& Recognizer::params() const {
  return impl_->params;
}
const ObjectModel& Recognizer::model(std::size_t i) const {
  return impl_->models.at(i);
}

Status Recognizer::add_model(ObjectModel model) {
  if (!model.prepared.valid()) {
    auto p = prepare_cloud(model.cloud, impl_->params.prepare);
    if (!p.ok()) return p.error();
    model.prepared = std::move(*p);
  }
  const auto c = impl_->cell(model.prepared.colour_mean());
  impl_->grid[cell_key(c[0], c[1], c[2])].push_back(impl_->models.size());
  impl_->models.push_back(std::move(model));
  return ok_status();
}

std::vector<std::size_t> Recognizer::candidates(const PreparedCloud& q) const {
  const auto& p = impl_->params;
  const Eigen::Vector3d qc = q.colour_mean();
  const auto c = impl_->cell(qc);
  std::vector<std::pair<double, std::size_t>> scored;
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz) {
        auto it = impl_->grid.find(cell_key(c[0] + dx, c[1] + dy, c[2] + dz));
        if (it == impl_->grid.end()) continue;
        for (std::size_t i : it->second) {
          const PreparedCloud& m = impl_->models[i].prepared;
          const double cd = (m.colour_mean() - qc).norm();
          if (cd > p.colour_radius) continue;
          // a partial view is not larger than the whole object
          if (q.extent_sorted()[0] > p.size_slack * m.extent_sorted()[0] + 0.02) continue;
          if (q.spread() > p.size_slack * m.spread() + 0.02) continue;
          const double sd = (q.extent_sorted() - m.extent_sorted()).cwiseMax(0.0).norm() / 0.05;
          scored.emplace_back(cd / p.colour_radius + sd, i);
        }
      }
  std::sort(scored.begin(), scored.end());
  std::vector<std::size_t> out;
  for (std::size_t k = 0; k < scored.size() && k < p.max_candidates; ++k)
    out.push_back(scored[k].second);
  return out;
}

Result<Recognition> Recognizer::recognise(const PointCloud& query) const {
  auto q = prepare_cloud(query, impl_->params.prepare);
  if (!q.ok()) return q.error();
  return recognise(*q);
}

Result<Recognition> Recognizer::recognise(const PreparedCloud& q) const {
  if (!q.valid()) return make_error("invalid_argument", "query cloud is not prepared", "query");
  const auto& p = impl_->params;
  Recognition best;
  const auto cands = candidates(q);
  best.candidates = cands.size();
  double best_err = 2.0;
  std::size_t best_i = 0;
  std::vector<std::pair<std::size_t, MergeMetrics>> scored;  // model index, metrics
  std::vector<double> scored_err;
  // gravity-aligned (4-DOF) pass first; the 6-DOF search only runs when no
  // candidate is recognised that way (objects lying on another face)
  auto pass = [&](DofMode mode) -> Status {
    RegistrationParams rp = p.registration;
    rp.mode = mode;
    for (std::size_t i : cands) {
      const ObjectModel& m = impl_->models[i];
      auto reg = register_clouds(q, m.prepared, rp);
      ++best.registrations;
      if (!reg.ok()) return reg.error();
      best.ms_matching += reg->ms_matching;
      best.ms_ransac += reg->ms_ransac;
      best.ms_icp += reg->ms_icp;
      if (!reg->ok) continue;
      const auto t0 = std::chrono::steady_clock::now();
      const MergeMetrics mm = compute_merge_metrics(q, m.prepared, reg->target_to_base, p.delta);
      double err = recognition_error(p, mm);
      MergeMetrics best_mm = mm;
      Eigen::Isometry3d x = reg->target_to_base;
      if (p.yaw_sweep && mm.distance_error < p.yaw_sweep_distance &&
          mm.colour_error > p.yaw_sweep_colour &&
          (q.colour_mean() - m.prepared.colour_mean()).norm() < p.yaw_sweep_mean_colour) {
        ++best.yaw_sweeps;
        const Eigen::Isometry3d turned = best_yaw_turn(q.data(), m.prepared.data(), x, p);
        // the turn as found: on a sphere or a cylinder, shape does not hold
        // the yaw, so the ICP below may drift off the colour's best turn
        const MergeMetrics sm = compute_merge_metrics(q, m.prepared, turned, p.delta);
        if (const double serr = recognition_error(p, sm); serr < err)
          err = serr, best_mm = sm, x = turned;
        RegistrationParams ip = p.registration;
        ip.mode = DofMode::kGravity4Dof;
        auto r = refine_icp(q, m.prepared, turned, ip);
        if (r.ok() && r->ok) {
          const MergeMetrics tm = compute_merge_metrics(q, m.prepared, r->target_to_base, p.delta);
          const double terr = recognition_error(p, tm);
          if (terr < err) err = terr, best_mm = tm, x = r->target_to_base;
        }
      }
      best.ms_metrics +=
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (!plausible(p, q, m, x)) {
        ++best.implausible;
        continue;
      }
      bool seen = false;
      for (std::size_t k = 0; k < scored.size(); ++k)
        if (scored[k].first == i) {
          seen = true;
          if (err < scored_err[k]) scored_err[k] = err, scored[k].second = best_mm;
        }
      if (!seen) scored.emplace_back(i, best_mm), scored_err.push_back(err);
      if (err < best_err) {
        best_err = err;
        best_i = i;
        best.metrics = best_mm;
        best.model_to_scene = x;
      }
      if (p.accept_error > 0 && best_err < p.accept_error) break;  // a clear match
    }
    return ok_status();
  };
  if (auto s = pass(p.registration.mode == DofMode::kFull6Dof ? DofMode::kFull6Dof
                                                              : DofMode::kGravity4Dof);
      !s)
    return s.error();
  if (p.registration.mode == DofMode::kAuto && best_err > p.unknown_threshold) {
    best.six_dof_pass = true;
    if (auto s = pass(DofMode::kFull6Dof); !s) return s.error();
  }
  for (std::size_t k = 0; k < scored.size(); ++k)
    best.ranked.push_back({impl_->models[scored[k].first].id, impl_->models[scored[k].first].label,
                           scored_err[k], scored[k].second});
  std::stable_sort(
      best.ranked.begin(), best.ranked.end(),
      [](const Recognition::Scored& x, const Recognition::Scored& y) { return x.error < y.error; });
  if (best_err > 1.0) return best;  // nothing registered
  best.error = best_err;
  best.model_id = impl_->models[best_i].id;
  if (best_err <= p.unknown_threshold) {
    best.known = true;
    best.label = impl_->models[best_i].label;
    for (ModelGrasp g : impl_->models[best_i].grasps) {
      g.pose_in_model = best.model_to_scene * g.pose_in_model;
      best.grasps.push_back(std::move(g));
    }
  }
  return best;
}

}  // namespace grasplab::learning
