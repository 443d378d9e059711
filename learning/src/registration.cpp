// Pairwise registration: preparation (filters, normals, keypoints,
// descriptors), descriptor matching, RANSAC (4-DOF gravity-aligned or
// 6-DOF) and point-to-plane ICP.
#include "grasplab/learning/registration.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <random>
#include <unordered_map>

#include "prepared_data.hpp"

namespace grasplab::learning {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

Status check_positive(double v, double lo, double hi, const char* field) {
  if (!std::isfinite(v) || v <= lo || v > hi)
    return make_error(
        "invalid_argument",
        std::string(field) + " must be in (" + std::to_string(lo) + ", " + std::to_string(hi) + "]",
        field);
  return ok_status();
}

Status validate_prepare(const PrepareParams& p) {
  for (auto [v, lo, hi, f] : {std::tuple{p.voxel_size, 0.0005, 0.1, "voxel_size"},
                              std::tuple{p.normal_radius, 0.001, 0.5, "normal_radius"},
                              std::tuple{p.keypoint_spacing, 0.0005, 0.5, "keypoint_spacing"},
                              std::tuple{p.feature_radius, 0.001, 0.5, "feature_radius"},
                              std::tuple{p.outlier_std_mul, 0.0, 100.0, "outlier_std_mul"}}) {
    if (auto s = check_positive(v, lo, hi, f); !s) return s;
  }
  if (p.outlier_neighbours < 0 || p.outlier_neighbours > 100)
    return make_error("invalid_argument", "outlier_neighbours must be in [0, 100]",
                      "outlier_neighbours");
  if (!std::isfinite(p.colour_weight) || p.colour_weight < 0)
    return make_error("invalid_argument", "colour_weight must be >= 0", "colour_weight");
  if (p.fine_voxel != 0)
    if (auto s = check_positive(p.fine_voxel, 0.0005, 0.05, "fine_voxel"); !s) return s;
  if (auto s = check_positive(p.fine_normal_radius, 0.001, 0.5, "fine_normal_radius"); !s) return s;
  return ok_status();
}

// Statistical outlier removal over k nearest neighbours.
std::vector<int> inliers_by_statistics(const Eigen::Matrix3Xf& xyz, int k, double std_mul) {
  std::vector<int> keep(static_cast<std::size_t>(xyz.cols()));
  std::iota(keep.begin(), keep.end(), 0);
  if (k <= 0 || xyz.cols() <= k + 1) return keep;
  detail::KdIndex idx(xyz);
  std::vector<double> mean_d(static_cast<std::size_t>(xyz.cols()));
  std::vector<int> nn;
  std::vector<float> sq;
  for (Eigen::Index i = 0; i < xyz.cols(); ++i) {
    idx.knn(xyz.col(i), k + 1, &nn, &sq);
    double s = 0;
    for (std::size_t j = 1; j < sq.size(); ++j) s += std::sqrt(sq[j]);
    mean_d[static_cast<std::size_t>(i)] =
        sq.size() > 1 ? s / static_cast<double>(sq.size() - 1) : 0;
  }
  double m = 0, m2 = 0;
  for (double d : mean_d) m += d;
  m /= static_cast<double>(mean_d.size());
  for (double d : mean_d) m2 += (d - m) * (d - m);
  const double sd = std::sqrt(m2 / static_cast<double>(mean_d.size()));
  keep.clear();
  for (std::size_t i = 0; i < mean_d.size(); ++i)
    if (mean_d[i] <= m + std_mul * sd) keep.push_back(static_cast<int>(i));
  return keep;
}

// The fine level (prepared_data.hpp): the input at params.fine_voxel, only
// where the coarse level kept a point within 1.5 coarse voxels (so the
// coarse outlier filter's verdict carries over), with PCA normals.
void build_fine_level(const Eigen::Matrix3Xf& xyz, const Eigen::Matrix3Xf& rgb,
                      const PrepareParams& params, PreparedCloud::Data* d) {
  Eigen::Matrix3Xf fx, fc;
  detail::voxel_downsample(xyz, rgb, static_cast<float>(params.fine_voxel), &fx, &fc);
  const auto keep_r = static_cast<float>(1.5 * params.voxel_size);
  std::vector<Eigen::Index> kept;
  float sq = 0;
  for (Eigen::Index i = 0; i < fx.cols(); ++i)
    if (d->index.nearest_within(fx.col(i), keep_r * keep_r, &sq) >= 0) kept.push_back(i);
  d->fine_xyz.resize(3, static_cast<Eigen::Index>(kept.size()));
  for (std::size_t k = 0; k < kept.size(); ++k)
    d->fine_xyz.col(static_cast<Eigen::Index>(k)) = fx.col(kept[k]);
  d->fine_index = detail::KdIndex(d->fine_xyz);
  d->fine_normals = detail::estimate_normals(d->fine_xyz, d->fine_index,
                                             static_cast<float>(params.fine_normal_radius));
}

}  // namespace

std::string to_string(StopReason r) {
  switch (r) {
    case StopReason::kConverged:
      return "converged";
    case StopReason::kMaxIterations:
      return "max_iterations";
    case StopReason::kTooFewCorrespondences:
      return "too_few_correspondences";
    case StopReason::kNoConsensus:
      return "no_consensus";
  }
  return "unknown";
}

Status validate_cloud(const PointCloud& cloud, std::size_t max_points, const std::string& field) {
  if (cloud.empty()) return make_error("invalid_argument", "point cloud is empty", field);
  if (cloud.size() > max_points)
    return make_error("too_large",
                      "point cloud has " + std::to_string(cloud.size()) + " points, at most " +
                          std::to_string(max_points) + " allowed",
                      field);
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    const auto& p = cloud.points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return make_error("invalid_argument", "point coordinate is not finite",
                        field + ".points[" + std::to_string(i) + "]");
    if (std::abs(p.x) > 1e3f || std::abs(p.y) > 1e3f || std::abs(p.z) > 1e3f)
      return make_error("invalid_argument", "point coordinate beyond 1000 m",
                        field + ".points[" + std::to_string(i) + "]");
  }
  return ok_status();
}

std::size_t PreparedCloud::size() const {
  return d_ ? static_cast<std::size_t>(d_->xyz.cols()) : 0;
}
std::size_t PreparedCloud::source_size() const {
  return d_ ? d_->source_size : 0;
}
std::size_t PreparedCloud::keypoint_count() const {
  return d_ ? d_->keypoints.size() : 0;
}
Eigen::AlignedBox3d PreparedCloud::bounds() const {
  return d_ ? d_->bounds : Eigen::AlignedBox3d();
}
Eigen::Vector3d PreparedCloud::centroid() const {
  return d_ ? d_->centroid : Eigen::Vector3d::Zero();
}
Eigen::Vector3d PreparedCloud::colour_mean() const {
  return d_ ? d_->colour_mean : Eigen::Vector3d::Zero();
}
Eigen::Vector3d PreparedCloud::colour_std() const {
  return d_ ? d_->colour_std : Eigen::Vector3d::Zero();
}
double PreparedCloud::intensity_mean() const {
  return d_ ? d_->intensity_mean : 0;
}
double PreparedCloud::intensity_std() const {
  return d_ ? d_->intensity_std : 0;
}
double PreparedCloud::spread() const {
  return d_ ? d_->spread : 0;
}
Eigen::Vector3d PreparedCloud::extent_sorted() const {
  return d_ ? d_->extent_sorted : Eigen::Vector3d::Zero();
}
PrepareTimes PreparedCloud::times() const {
  return d_ ? d_->times : PrepareTimes{};
}

PointCloud PreparedCloud::to_cloud() const {
  PointCloud c;
  if (!d_) return c;
  c.frame = d_->frame;
  c.points.resize(static_cast<std::size_t>(d_->xyz.cols()));
  for (Eigen::Index i = 0; i < d_->xyz.cols(); ++i) {
    auto& p = c.points[static_cast<std::size_t>(i)];
    p.x = d_->xyz(0, i);
    p.y = d_->xyz(1, i);
    p.z = d_->xyz(2, i);
    p.r = static_cast<std::uint8_t>(std::clamp(std::lround(d_->rgb(0, i)), 0L, 255L));
    p.g = static_cast<std::uint8_t>(std::clamp(std::lround(d_->rgb(1, i)), 0L, 255L));
    p.b = static_cast<std::uint8_t>(std::clamp(std::lround(d_->rgb(2, i)), 0L, 255L));
  }
  return c;
}

Result<PreparedCloud> prepare_cloud(const PointCloud& cloud, const PrepareParams& params) {
  if (auto s = validate_prepare(params); !s) return s.error();
  if (auto s = validate_cloud(cloud, params.max_points); !s) return s.error();
  auto d = std::make_shared<PreparedCloud::Data>();
  d->frame = cloud.frame;
  d->source_size = cloud.size();

  Eigen::Matrix3Xf xyz(3, static_cast<Eigen::Index>(cloud.size()));
  Eigen::Matrix3Xf rgb(3, static_cast<Eigen::Index>(cloud.size()));
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud.points[i];
    xyz.col(static_cast<Eigen::Index>(i)) << p.x, p.y, p.z;
    rgb.col(static_cast<Eigen::Index>(i)) << p.r, p.g, p.b;
  }
  // downsample, then drop isolated points
  auto t0 = Clock::now();
  Eigen::Matrix3Xf vx, vc;
  detail::voxel_downsample(xyz, rgb, static_cast<float>(params.voxel_size), &vx, &vc);
  const auto keep = inliers_by_statistics(vx, params.outlier_neighbours, params.outlier_std_mul);
  if (keep.size() < params.min_points)
    return make_error("too_few_points",
                      "only " + std::to_string(keep.size()) +
                          " points remain after downsampling and filtering, at least " +
                          std::to_string(params.min_points) + " needed",
                      "cloud");
  d->xyz.resize(3, static_cast<Eigen::Index>(keep.size()));
  d->rgb.resize(3, static_cast<Eigen::Index>(keep.size()));
  for (std::size_t i = 0; i < keep.size(); ++i) {
    d->xyz.col(static_cast<Eigen::Index>(i)) = vx.col(keep[i]);
    d->rgb.col(static_cast<Eigen::Index>(i)) = vc.col(keep[i]);
  }
  const Eigen::Index n = d->xyz.cols();
  d->times.filter = ms_since(t0);
  t0 = Clock::now();
  d->index = detail::KdIndex(d->xyz);
  d->normals = detail::estimate_normals(d->xyz, d->index, static_cast<float>(params.normal_radius));
  if (params.fine_voxel > 0) build_fine_level(xyz, rgb, params, d.get());
  d->times.normals = ms_since(t0);
  t0 = Clock::now();

  // uniform keypoints: per cell, the point nearest the cell's mean; a
  // cloud with more than max_keypoints cells is gridded again with cells
  // widened by the square root of the excess (surfaces: count ~ 1 / s^2)
  double spacing = params.keypoint_spacing;
  for (int attempt = 0; attempt < 4; ++attempt) {
    d->keypoints.clear();
    std::unordered_map<std::int64_t, std::pair<Eigen::Vector3f, std::vector<int>>> cells;
    std::vector<std::int64_t> order;
    const float s = static_cast<float>(spacing);
    for (Eigen::Index i = 0; i < n; ++i) {
      const auto kx = static_cast<std::int64_t>(std::floor(d->xyz(0, i) / s));
      const auto ky = static_cast<std::int64_t>(std::floor(d->xyz(1, i) / s));
      const auto kz = static_cast<std::int64_t>(std::floor(d->xyz(2, i) / s));
      const std::int64_t key = (kx * 73856093LL) ^ (ky * 19349663LL) ^ (kz * 83492791LL);
      auto [it, inserted] = cells.try_emplace(key, Eigen::Vector3f::Zero(), std::vector<int>{});
      if (inserted) order.push_back(key);
      it->second.first += d->xyz.col(i);
      it->second.second.push_back(static_cast<int>(i));
    }
    for (auto key : order) {
      const auto& [sum, members] = cells[key];
      const Eigen::Vector3f m = sum / static_cast<float>(members.size());
      int best = members[0];
      float bd = 1e30f;
      for (int j : members) {
        const float dd = (d->xyz.col(j) - m).squaredNorm();
        if (dd < bd) bd = dd, best = j;
      }
      d->keypoints.push_back(best);
    }
    if (params.max_keypoints == 0 || d->keypoints.size() <= params.max_keypoints) break;
    spacing *= 1.05 * std::sqrt(static_cast<double>(d->keypoints.size()) /
                                static_cast<double>(params.max_keypoints));
  }
  // descriptors: FPFH (shape) + mean and sd of neighbourhood colour
  const auto fr = static_cast<float>(params.feature_radius);
  const Eigen::MatrixXf fpfh =
      params.pcl_fpfh ? detail::compute_fpfh(d->xyz, d->normals, d->keypoints, fr)
                      : detail::compute_fpfh_own(d->xyz, d->normals, d->index, d->keypoints, fr);
  const auto k = static_cast<Eigen::Index>(d->keypoints.size());
  d->descriptors.resize(39, k);
  d->descriptors.topRows(33) = fpfh;
  std::vector<int> nb;
  std::vector<float> sq;
  for (Eigen::Index j = 0; j < k; ++j) {
    d->index.radius(d->xyz.col(d->keypoints[static_cast<std::size_t>(j)]),
                    static_cast<float>(params.feature_radius), &nb, &sq);
    Eigen::Vector3f m = Eigen::Vector3f::Zero(), m2 = Eigen::Vector3f::Zero();
    for (int i : nb) {
      const Eigen::Vector3f c = d->rgb.col(i) / 255.0f;
      m += c;
      m2 += c.cwiseProduct(c);
    }
    const float cnt = std::max<float>(1.0f, static_cast<float>(nb.size()));
    m /= cnt;
    const Eigen::Vector3f sd = (m2 / cnt - m.cwiseProduct(m)).cwiseMax(0.0f).cwiseSqrt();
    const auto w = static_cast<float>(params.colour_weight);
    d->descriptors.block(33, j, 3, 1) = w * m;
    d->descriptors.block(36, j, 3, 1) = w * sd;
  }
  d->descriptor_sqnorm = d->descriptors.colwise().squaredNorm().transpose();
  d->times.descriptors = ms_since(t0);
  t0 = Clock::now();

  // pre-computable attributes
  const Eigen::Matrix3Xd p = d->xyz.cast<double>();
  for (Eigen::Index i = 0; i < n; ++i) d->bounds.extend(p.col(i));
  d->centroid = p.rowwise().mean();
  const Eigen::Matrix3Xd c = d->rgb.cast<double>();
  d->colour_mean = c.rowwise().mean();
  d->colour_std = ((c.colwise() - d->colour_mean).array().square().rowwise().mean()).sqrt();
  const Eigen::RowVectorXd inten = c.colwise().sum();
  d->intensity_mean = inten.mean();
  d->intensity_std = std::sqrt((inten.array() - d->intensity_mean).square().mean());
  d->spread = detail::exact_diameter(d->xyz);
  const Eigen::Matrix3Xd centred = p.colwise() - d->centroid;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(centred * centred.transpose());
  const Eigen::Matrix3Xd proj = es.eigenvectors().transpose() * centred;
  Eigen::Vector3d ext = proj.rowwise().maxCoeff() - proj.rowwise().minCoeff();
  std::sort(ext.data(), ext.data() + 3, std::greater<>());
  d->extent_sorted = ext;
  {
    Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
    Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
    int used = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector2d nh = d->normals.col(i).head<2>().cast<double>();
      if (nh.norm() < 0.7) continue;
      const Eigen::Vector2d u = nh.normalized();
      const Eigen::Matrix2d perp = Eigen::Matrix2d::Identity() - u * u.transpose();
      a += perp;
      rhs += perp * d->xyz.col(i).head<2>().cast<double>();
      ++used;
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es2(a);
    if (used >= 10 && es2.eigenvalues()(0) > 0.15 * used) {
      const Eigen::Vector2d axis = a.ldlt().solve(rhs);
      // an axis far outside the object is a flat face's artefact
      if (axis.allFinite() && (axis - d->centroid.head<2>()).norm() < d->spread)
        d->vertical_axis = axis;
    }
  }
  d->times.attributes = ms_since(t0);
  return PreparedCloud(std::move(d));
}

namespace {

struct Match {
  int t;  // target point index
  int b;  // base point index
};

// k nearest base descriptors for every target keypoint.
std::vector<Match> match_descriptors(const PreparedCloud::Data& base,
                                     const PreparedCloud::Data& target, int k) {
  std::vector<Match> out;
  const auto kb = base.descriptors.cols(), kt = target.descriptors.cols();
  if (kb == 0 || kt == 0) return out;
  // squared distances ||t||^2 + ||b||^2 - 2 t.b as one matrix product
  Eigen::MatrixXf d2 = -2.0f * (target.descriptors.transpose() * base.descriptors);
  d2.colwise() += target.descriptor_sqnorm;
  d2.rowwise() += base.descriptor_sqnorm.transpose();
  k = std::min<int>(k, static_cast<int>(kb));
  std::vector<int> order(static_cast<std::size_t>(kb));
  for (Eigen::Index i = 0; i < kt; ++i) {
    std::iota(order.begin(), order.end(), 0);
    std::partial_sort(order.begin(), order.begin() + k, order.end(),
                      [&](int a, int b) { return d2(i, a) < d2(i, b); });
    for (int j = 0; j < k; ++j)
      out.push_back({target.keypoints[static_cast<std::size_t>(i)],
                     base.keypoints[static_cast<std::size_t>(order[static_cast<std::size_t>(j)])]});
  }
  return out;
}

struct Hypothesis {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  int inliers = 0;
};

int count_inliers(const std::vector<Match>& m, const Eigen::Matrix3Xf& tp,
                  const Eigen::Matrix3Xf& bp, const Eigen::Matrix3f& r, const Eigen::Vector3f& t,
                  float d2) {
  int n = 0;
  for (const auto& c : m)
    if ((r * tp.col(c.t) + t - bp.col(c.b)).squaredNorm() < d2) ++n;
  return n;
}

// Fitness and RMSE of a transform: target points with a base point nearby.
// With keypoints_only, only the target's keypoints are scored (fast).
// With colour_tol > 0, a pair counts only if its RGB distance is below
// colour_tol as well (tells symmetric poses of differently coloured faces
// apart).
void score(const PreparedCloud::Data& base, const PreparedCloud::Data& target,
           const Eigen::Isometry3d& x, double dist, double* fitness, double* rmse,
           bool keypoints_only = false, double colour_tol = 0) {
  const Eigen::Matrix3f r = x.linear().cast<float>();
  const Eigen::Vector3f t = x.translation().cast<float>();
  const float d2 = static_cast<float>(dist * dist);
  const float c2 = static_cast<float>(colour_tol * colour_tol);
  int in = 0;
  double s = 0;
  auto one = [&](Eigen::Index i) {
    float sq = 0;
    const int j = base.index.nearest_within(r * target.xyz.col(i) + t, d2, &sq);
    if (j < 0) return;
    if (c2 > 0 && (base.rgb.col(j) - target.rgb.col(i)).squaredNorm() > c2) return;
    ++in;
    s += sq;
  };
  Eigen::Index n = 0;
  if (keypoints_only) {
    for (int k : target.keypoints) one(k);
    n = static_cast<Eigen::Index>(target.keypoints.size());
  } else {
    for (Eigen::Index i = 0; i < target.xyz.cols(); ++i) one(i);
    n = target.xyz.cols();
  }
  *fitness = static_cast<double>(in) / static_cast<double>(std::max<Eigen::Index>(1, n));
  *rmse = in > 0 ? std::sqrt(s / in) : 0.0;
}

// Least-squares rotation + translation mapping the columns of src onto dst.
void kabsch(const Eigen::Matrix3f& src, const Eigen::Matrix3f& dst, Eigen::Matrix3f* r,
            Eigen::Vector3f* t) {
  const Eigen::Matrix3d s = src.cast<double>(), d = dst.cast<double>();
  const Eigen::Vector3d ms = s.rowwise().mean(), md = d.rowwise().mean();
  const Eigen::Matrix3d h = (s.colwise() - ms) * (d.colwise() - md).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d fix = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) fix(2, 2) = -1;
  const Eigen::Matrix3d rot = svd.matrixV() * fix * svd.matrixU().transpose();
  *r = rot.cast<float>();
  *t = (md - rot * ms).cast<float>();
}

// RANSAC over descriptor matches; returns the best few hypotheses.
std::vector<Hypothesis> ransac(const PreparedCloud::Data& base, const PreparedCloud::Data& target,
                               const std::vector<Match>& m, bool six_dof,
                               const RegistrationParams& p) {
  std::vector<Hypothesis> top;
  const int need = six_dof ? 3 : 2;
  if (static_cast<int>(m.size()) < need) return top;
  std::mt19937_64 rng(p.seed + (six_dof ? 7919 : 0));
  std::uniform_int_distribution<std::size_t> pick(0, m.size() - 1);
  const float inl = static_cast<float>(p.ransac_inlier_distance);
  const float inl2 = inl * inl;
  const float min_edge = std::max(2.0f * inl, 0.02f);
  const float sim = static_cast<float>(p.edge_similarity);
  const auto& tp = target.xyz;
  const auto& bp = base.xyz;
  // kept for the shape+colour re-ranking: 6-DOF keeps more (a box and its
  // half-turns have near-equal inlier counts; colour tells them apart)
  const std::size_t kTop = six_dof ? 60 : 20;
  auto keep_top = [&](const Hypothesis& h) {
    top.push_back(h);
    std::sort(top.begin(), top.end(),
              [](const Hypothesis& a, const Hypothesis& b) { return a.inliers > b.inliers; });
    if (top.size() > kTop) top.pop_back();
  };
  int worst_kept = 0;
  auto consider = [&](const Eigen::Matrix3f& r, const Eigen::Vector3f& t) {
    const int n = count_inliers(m, tp, bp, r, t, inl2);
    if (n < need + 1 || (top.size() >= kTop && n <= worst_kept)) return;
    Hypothesis h;
    h.t.linear() = r.cast<double>();
    h.t.translation() = t.cast<double>();
    h.inliers = n;
    keep_top(h);
    worst_kept = top.back().inliers;
  };
  if (!six_dof) {
    // exhaustive 1-point hypotheses: with gravity known, one correspondence
    // whose normals are not vertical fixes yaw (from the horizontal normal
    // directions) and translation
    for (const auto& c : m) {
      const Eigen::Vector3f nt = target.normals.col(c.t), nb = base.normals.col(c.b);
      if (nt.head<2>().norm() < 0.5f || nb.head<2>().norm() < 0.5f) continue;
      if (std::abs(nt.z() - nb.z()) > 0.3f) continue;
      const float yaw = std::atan2(nb.y(), nb.x()) - std::atan2(nt.y(), nt.x());
      const Eigen::Matrix3f r = Eigen::AngleAxisf(yaw, Eigen::Vector3f::UnitZ()).toRotationMatrix();
      consider(r, bp.col(c.b) - r * tp.col(c.t));
    }
  }
  // 4-DOF: ransac_iterations samples. 6-DOF: ransac_iterations samples that
  // pass the prerejection (most 3-point samples fail it, and a rejected
  // sample costs a few flops), at most 20 x as many drawn
  int scored = 0;
  const int max_draws = six_dof ? 20 * p.ransac_iterations : p.ransac_iterations;
  for (int it = 0; it < max_draws && (!six_dof || scored < p.ransac_iterations); ++it) {
    const Match& a = m[pick(rng)];
    const Match& b = m[pick(rng)];
    if (a.t == b.t || a.b == b.b) continue;
    Eigen::Matrix3f r;
    Eigen::Vector3f t;
    if (!six_dof) {
      const Eigen::Vector3f dt = tp.col(b.t) - tp.col(a.t), db = bp.col(b.b) - bp.col(a.b);
      // rotation about z keeps height differences and horizontal lengths
      if (std::abs(dt.z() - db.z()) > inl) continue;
      const float lt = dt.head<2>().norm(), lb = db.head<2>().norm();
      if (lt < min_edge || lb < min_edge) continue;
      if (std::min(lt, lb) / std::max(lt, lb) < sim) continue;
      const float yaw = std::atan2(db.y(), db.x()) - std::atan2(dt.y(), dt.x());
      r = Eigen::AngleAxisf(yaw, Eigen::Vector3f::UnitZ()).toRotationMatrix();
      t = 0.5f * (bp.col(a.b) + bp.col(b.b)) - r * 0.5f * (tp.col(a.t) + tp.col(b.t));
    } else {
      const Match& c = m[pick(rng)];
      if (c.t == a.t || c.t == b.t || c.b == a.b || c.b == b.b) continue;
      const int ti[3] = {a.t, b.t, c.t}, bi[3] = {a.b, b.b, c.b};
      bool good = true;
      for (int u = 0; u < 3 && good; ++u) {
        const int v = (u + 1) % 3;
        const float lt = (tp.col(ti[u]) - tp.col(ti[v])).norm();
        const float lb = (bp.col(bi[u]) - bp.col(bi[v])).norm();
        if (lt < min_edge || lb < min_edge || std::min(lt, lb) / std::max(lt, lb) < sim)
          good = false;
      }
      if (!good) continue;
      Eigen::Matrix3f src, dst;
      for (int u = 0; u < 3; ++u) {
        src.col(u) = tp.col(ti[u]);
        dst.col(u) = bp.col(bi[u]);
      }
      // reject nearly collinear samples
      if ((src.col(1) - src.col(0)).cross(src.col(2) - src.col(0)).norm() <
          min_edge * min_edge * 0.5f)
        continue;
      kabsch(src, dst, &r, &t);
      ++scored;
    }
    consider(r, t);
  }
  return top;
}

constexpr double kPointWeight = 0.02;

// One level of a prepared cloud for ICP: the coarse level (the prepared
// points) or the fine level.
struct Level {
  const Eigen::Matrix3Xf& xyz;
  const Eigen::Matrix3Xf& normals;
  const detail::KdIndex& index;
};
Level coarse_level(const PreparedCloud::Data& d) {
  return {d.xyz, d.normals, d.index};
}
Level fine_level(const PreparedCloud::Data& d) {
  return {d.fine_xyz, d.fine_normals, d.fine_index};
}

struct IcpSettings {
  bool four_dof = true;
  int iterations = 30;
  double max_distance = 0.012;  // m
  double tolerance = 1e-5;
  // at most this many target points per iteration (an even stride through
  // the level's points; 0 = all): bounds the cost on large objects
  int max_points = 0;
};

// Point-to-plane ICP (with a weak point-to-point term), yaw + translation
// only when four_dof. Rotations are linearised about the moved
// target centroid `tc` (target frame).
RegistrationResult icp_levels(const Level& base, const Level& target, const Eigen::Vector3d& tc,
                              Eigen::Isometry3d x, const IcpSettings& s) {
  RegistrationResult res;
  res.reason = StopReason::kMaxIterations;
  const float max2 = static_cast<float>(s.max_distance * s.max_distance);
  const int dof = s.four_dof ? 4 : 6;
  using Row = Eigen::Matrix<double, 6, 1>;
  // the Jacobian row of a residual whose gradient in the moved point is g
  auto row = [&](const Eigen::Vector3d& qd, const Eigen::Vector3d& g) {
    Row j;
    if (s.four_dof) {
      j << g.dot(Eigen::Vector3d(-qd.y(), qd.x(), 0.0)), g.x(), g.y(), g.z(), 0, 0;
    } else {
      j.head<3>() = qd.cross(g);
      j.tail<3>() = g;
    }
    return j;
  };
  const Eigen::Index n = target.xyz.cols();
  const Eigen::Index stride =
      s.max_points > 0 && n > s.max_points ? (n + s.max_points - 1) / s.max_points : 1;
  for (int it = 0; it < s.iterations; ++it) {
    Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Zero();
    Row atb = Row::Zero();
    int pairs = 0;
    const Eigen::Matrix3f r = x.linear().cast<float>();
    const Eigen::Vector3f t = x.translation().cast<float>();
    // rotations are linearised about the moved target's centroid, which
    // keeps the system well conditioned far from the frame origin
    const Eigen::Vector3d c = x * tc;
    for (Eigen::Index i = 0; i < target.xyz.cols(); i += stride) {
      const Eigen::Vector3f q = r * target.xyz.col(i) + t;
      float sq = 0;
      const int j = base.index.nearest_within(q, max2, &sq);
      if (j < 0) continue;
      const Eigen::Vector3d qd = q.cast<double>() - c;
      const Eigen::Vector3d nb = base.normals.col(j).cast<double>();
      const Eigen::Vector3d e = q.cast<double>() - base.xyz.col(j).cast<double>();
      const Row jr = row(qd, nb);
      ata += jr * jr.transpose();
      atb -= jr * nb.dot(e);
      // a weak point-to-point term holds the cloud where planes alone let
      // it slide (flat objects, single faces)
      for (int a = 0; a < 3; ++a) {
        const Row jp = row(qd, Eigen::Vector3d::Unit(a));
        ata += kPointWeight * jp * jp.transpose();
        atb -= kPointWeight * jp * e[a];
      }
      ++pairs;
    }
    res.iterations = it + 1;
    if (pairs < 2 * dof) {
      res.reason = StopReason::kTooFewCorrespondences;
      break;
    }
    // Levenberg-style damping: directions the pairs do not constrain
    // (sliding along a plane) stay put instead of running away
    const double damp = 1e-4 * std::max(1e-12, ata.trace() / dof);
    Row delta = Row::Zero();
    if (s.four_dof) {
      Eigen::Matrix4d a = ata.topLeftCorner<4, 4>() + damp * Eigen::Matrix4d::Identity();
      delta.head<4>() = a.ldlt().solve(atb.head<4>());
    } else {
      Eigen::Matrix<double, 6, 6> a = ata + damp * Eigen::Matrix<double, 6, 6>::Identity();
      delta = a.ldlt().solve(atb);
    }
    if (!delta.allFinite()) {
      res.reason = StopReason::kTooFewCorrespondences;
      break;
    }
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
    Eigen::Vector3d tr = Eigen::Vector3d::Zero();
    double rot_norm = 0;
    if (s.four_dof) {
      rot = Eigen::AngleAxisd(delta(0), Eigen::Vector3d::UnitZ()).toRotationMatrix();
      tr = delta.segment<3>(1);
      rot_norm = std::abs(delta(0));
    } else {
      const Eigen::Vector3d w = delta.head<3>();
      rot_norm = w.norm();
      if (rot_norm > 1e-12) rot = Eigen::AngleAxisd(rot_norm, w / rot_norm).toRotationMatrix();
      tr = delta.tail<3>();
    }
    // q' = c + R (q - c) + t
    Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
    step.linear() = rot;
    step.translation() = c - rot * c + tr;
    x = step * x;
    if (rot_norm + tr.norm() < s.tolerance) {
      res.reason = StopReason::kConverged;
      break;
    }
  }
  // re-orthonormalise against drift
  Eigen::Quaterniond qn(x.linear());
  x.linear() = qn.normalized().toRotationMatrix();
  res.target_to_base = x;
  res.ok = res.reason == StopReason::kConverged || res.reason == StopReason::kMaxIterations;
  return res;
}

// ICP on the coarse levels with the registration's settings. Runs at most
// `iterations` (default p.icp_iterations) iterations; with `score_result`
// false the fitness is left at 0 (a coarse stage).
RegistrationResult icp(const PreparedCloud::Data& base, const PreparedCloud::Data& target,
                       Eigen::Isometry3d x, bool four_dof, const RegistrationParams& p,
                       int iterations = -1, bool score_result = true) {
  IcpSettings s;
  s.four_dof = four_dof;
  s.iterations = iterations < 0 ? p.icp_iterations : iterations;
  s.max_distance = p.icp_max_distance;
  s.tolerance = p.icp_tolerance;
  s.max_points = p.icp_max_points;
  RegistrationResult res =
      icp_levels(coarse_level(base), coarse_level(target), target.centroid, x, s);
  if (score_result)
    score(base, target, res.target_to_base, p.fitness_distance, &res.fitness, &res.inlier_rmse);
  return res;
}

// The final precise ICP on the fine levels (point-to-plane), two passes at
// fine_icp_max_distance and half of it. Keeps the
// coarse result when a level is missing or the fine ICP fails.
void refine_fine(const PreparedCloud::Data& base, const PreparedCloud::Data& target, bool four_dof,
                 const RegistrationParams& p, RegistrationResult* best) {
  if (p.fine_icp_iterations <= 0 || base.fine_xyz.cols() < 12 || target.fine_xyz.cols() < 12)
    return;
  IcpSettings s;
  s.four_dof = four_dof;
  s.iterations = p.fine_icp_iterations;
  s.tolerance = p.icp_tolerance * 0.1;
  s.max_points = p.fine_icp_max_points;
  Eigen::Isometry3d x = best->target_to_base;
  for (double d : {p.fine_icp_max_distance, 0.5 * p.fine_icp_max_distance}) {
    s.max_distance = d;
    const RegistrationResult r =
        icp_levels(fine_level(base), fine_level(target), target.centroid, x, s);
    if (!r.ok) return;
    x = r.target_to_base;
  }
  // a fine result that moved far from the coarse one is not a refinement
  const Eigen::Isometry3d d = best->target_to_base.inverse() * x;
  if (d.translation().norm() > p.icp_max_distance || Eigen::AngleAxisd(d.linear()).angle() > 0.1)
    return;
  best->target_to_base = x;
  score(base, target, x, p.fitness_distance, &best->fitness, &best->inlier_rmse);
}

Status validate_registration(const PreparedCloud& base, const PreparedCloud& target,
                             const RegistrationParams& p) {
  if (!base.valid()) return make_error("invalid_argument", "base cloud is not prepared", "base");
  if (!target.valid())
    return make_error("invalid_argument", "target cloud is not prepared", "target");
  if (p.ransac_iterations < 1 || p.ransac_iterations > 1'000'000)
    return make_error("invalid_argument", "ransac_iterations must be in [1, 1000000]",
                      "ransac_iterations");
  if (p.icp_iterations < 0 || p.icp_iterations > 1000)
    return make_error("invalid_argument", "icp_iterations must be in [0, 1000]", "icp_iterations");
  if (p.icp_coarse_iterations < 0 || p.icp_coarse_iterations > 1000)
    return make_error("invalid_argument", "icp_coarse_iterations must be in [0, 1000]",
                      "icp_coarse_iterations");
  if (p.matches_per_keypoint < 1 || p.matches_per_keypoint > 20)
    return make_error("invalid_argument", "matches_per_keypoint must be in [1, 20]",
                      "matches_per_keypoint");
  for (auto [v, f] : {std::pair{p.ransac_inlier_distance, "ransac_inlier_distance"},
                      std::pair{p.icp_max_distance, "icp_max_distance"},
                      std::pair{p.fitness_distance, "fitness_distance"}}) {
    if (auto s = check_positive(v, 0.0, 1.0, f); !s) return s;
  }
  if (!(p.edge_similarity > 0 && p.edge_similarity < 1))
    return make_error("invalid_argument", "edge_similarity must be in (0, 1)", "edge_similarity");
  return ok_status();
}

// Turns about the vertical that the descriptors miss: an object that is
// nearly round (a mug whose handle is a few points in a hundred, a bowl, a
// can, a ball) fits its shape at many turns, and RANSAC's hypotheses are
// dominated by the round part; a striped ball's turns differ only in colour.
// When the shape fits (fitness >= 0.7) and the colours present agree (mean
// colours within 40), the target is turned about the vertical axis through
// its moved centroid (9 degree steps, then 3 around the two best turns at
// least 30 degrees apart), target keypoints scored by the share near a base
// point of similar colour at half the RANSAC inlier distance (tight enough
// that a handle off by a few centimetres counts); the two best turns are
// refined by ICP and one replaces the result if it explains more target
// points in shape and colour.
void yaw_sweep(const PreparedCloud::Data& b, const PreparedCloud::Data& t,
               const RegistrationParams& p, RegistrationResult* best) {
  if (best->fitness < 0.7 || (b.colour_mean - t.colour_mean).norm() > 40.0) return;
  double sc = 0, rm = 0;
  score(b, t, best->target_to_base, p.fitness_distance, &sc, &rm, false, p.colour_tolerance);
  if (sc >= 0.8 * best->fitness) return;  // the colours agree where the shape does
  // about the base's axis of revolution when it has one near the moved
  // target, else about the moved target's centroid
  Eigen::Vector3d c = best->target_to_base * t.centroid;
  if (b.vertical_axis && (*b.vertical_axis - c.head<2>()).norm() < 0.05)
    c.head<2>() = *b.vertical_axis;
  auto turned = [&](double yaw) {
    Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
    turn.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).matrix();
    turn.translation() = c - turn.linear() * c;
    return turn * best->target_to_base;
  };
  constexpr double kStep = 3.14159265358979 / 60;  // 3 degrees
  const double d = 0.5 * p.ransac_inlier_distance;
  std::vector<std::pair<double, double>> coarse;  // (score, yaw)
  double f = 0;
  for (int k = 1; k < 40; ++k) {
    score(b, t, turned(3 * k * kStep), d, &f, &rm, true, p.colour_tolerance);
    coarse.emplace_back(f, 3 * k * kStep);
  }
  std::sort(coarse.begin(), coarse.end(), std::greater<>());
  std::vector<double> seeds;
  for (const auto& [fs, yaw] : coarse) {
    bool apart = true;
    for (double y : seeds)
      if (std::abs(std::remainder(y - yaw, 2 * 3.14159265358979)) < 10 * kStep) apart = false;
    if (apart) seeds.push_back(yaw);
    if (seeds.size() == 2) break;
  }
  for (double s0 : seeds) {
    double top = -1, top_yaw = s0;
    for (int k = -2; k <= 2; ++k) {
      score(b, t, turned(s0 + k * kStep), d, &f, &rm, true, p.colour_tolerance);
      if (f > top) top = f, top_yaw = s0 + k * kStep;
    }
    RegistrationResult r = icp(b, t, turned(top_yaw), true, p);
    if (!r.ok) continue;
    double rsc = 0;
    score(b, t, r.target_to_base, p.fitness_distance, &rsc, &rm, false, p.colour_tolerance);
    if (rsc > sc) {
      r.ransac_inliers = best->ransac_inliers;
      *best = r;
      sc = rsc;
    }
  }
}

// Shape alone cannot tell a box-like object from its half-turns (a truck end
// for end, a book with its spine and page ends swapped): the best result is
// turned by 180 degrees about the vertical through the moved target's
// centroid (6-DOF: also about the moved target's principal axes), each turn
// refined by the coarse ICP stage and scored by the share of target points
// near a base point of similar colour; a turn that explains clearly more
// (2 points in 100) is refined to the end and replaces the result if it
// still does. A truly symmetric object scores alike both ways and keeps its
// result.
void test_half_turns(const PreparedCloud::Data& b, const PreparedCloud::Data& t, bool six_dof,
                     const RegistrationParams& p, RegistrationResult* best) {
  double sc0 = 0, rm = 0;
  score(b, t, best->target_to_base, p.fitness_distance, &sc0, &rm, false, p.colour_tolerance);
  const Eigen::Vector3d c = best->target_to_base * t.centroid;
  // the turn's pivot: a partial view's centroid is off the object's centre,
  // and a half-turn about it lands the target centimetres away, beyond the
  // ICP's reach; so the vertical turn is also tried about the base's centroid
  // and the centre of the base's bounding box (horizontally)
  std::vector<Eigen::Vector3d> pivots = {
      c, Eigen::Vector3d(b.centroid.x(), b.centroid.y(), c.z()),
      Eigen::Vector3d(b.bounds.center().x(), b.bounds.center().y(), c.z())};
  std::vector<Eigen::Vector3d> axes = {Eigen::Vector3d::UnitZ()};
  if (six_dof) {
    const Eigen::Matrix3Xd moved =
        (best->target_to_base.linear() * t.xyz.cast<double>()).colwise() +
        best->target_to_base.translation();
    const Eigen::Matrix3Xd centred = moved.colwise() - c;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(centred * centred.transpose());
    for (int k = 0; k < 3; ++k) axes.push_back(es.eigenvectors().col(k));
  }
  const int coarse =
      std::max(1, std::min(p.icp_coarse_iterations > 0 ? p.icp_coarse_iterations : p.icp_iterations,
                           p.icp_iterations));
  double top = sc0 + 0.02;
  std::optional<Eigen::Isometry3d> winner;
  for (std::size_t k = 0; k < axes.size(); ++k) {
    // the vertical axis (k = 0) about each pivot, the others about c
    for (std::size_t j = 0; j < (k == 0 ? pivots.size() : 1); ++j) {
      const Eigen::Vector3d& o = k == 0 ? pivots[j] : c;
      Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
      turn.linear() = Eigen::AngleAxisd(3.14159265358979323846, axes[k].normalized()).matrix();
      turn.translation() = o - turn.linear() * o;
      const RegistrationResult r =
          icp(b, t, turn * best->target_to_base, !six_dof, p, coarse, false);
      if (!r.ok) continue;
      double sc = 0;
      score(b, t, r.target_to_base, p.fitness_distance, &sc, &rm, false, p.colour_tolerance);
      if (sc > top) top = sc, winner = r.target_to_base;
    }
  }
  if (!winner) return;
  RegistrationResult r = icp(b, t, *winner, !six_dof, p, p.icp_iterations - coarse);
  if (!r.ok) return;
  double sc = 0;
  score(b, t, r.target_to_base, p.fitness_distance, &sc, &rm, false, p.colour_tolerance);
  if (sc <= sc0) return;
  r.iterations += best->iterations;
  r.ransac_inliers = best->ransac_inliers;
  *best = r;
}

RegistrationResult search(const PreparedCloud::Data& b, const PreparedCloud::Data& t,
                          const std::vector<Match>& matches, bool six_dof,
                          const RegistrationParams& p) {
  RegistrationResult res;
  auto t0 = Clock::now();
  const auto hyps = ransac(b, t, matches, six_dof, p);
  res.ms_ransac = ms_since(t0);
  if (hyps.empty()) {
    res.reason = static_cast<int>(matches.size()) < (six_dof ? 3 : 2)
                     ? StopReason::kTooFewCorrespondences
                     : StopReason::kNoConsensus;
    res.used_6dof = six_dof;
    return res;
  }
  // the hypotheses that explain most of the target's keypoints seed ICP
  t0 = Clock::now();
  std::vector<std::pair<double, std::size_t>> ranked;
  for (std::size_t i = 0; i < hyps.size(); ++i) {
    double f = 0, r = 0;
    score(b, t, hyps[i].t, p.ransac_inlier_distance, &f, &r, true, p.colour_tolerance);
    ranked.emplace_back(f, i);
  }
  std::sort(ranked.begin(), ranked.end(), std::greater<>());
  res.ms_ransac += ms_since(t0);
  t0 = Clock::now();
  RegistrationResult best;
  best.reason = StopReason::kNoConsensus;
  // refine the best few distinct hypotheses (duplicates within 1 cm and
  // ~6 degrees at the target's centroid are skipped)
  constexpr std::size_t kRefined = 4;
  std::vector<std::size_t> chosen;
  for (const auto& [f, i] : ranked) {
    if (chosen.size() >= kRefined) break;
    bool dup = false;
    for (std::size_t j : chosen) {
      const Eigen::Isometry3d d = hyps[j].t.inverse() * hyps[i].t;
      const double ang = Eigen::AngleAxisd(d.linear()).angle();
      if (ang < 0.1 && (hyps[j].t * t.centroid - hyps[i].t * t.centroid).norm() < 0.01) dup = true;
    }
    if (!dup) chosen.push_back(i);
  }
  // the refined result that explains most target points in shape and
  // colour wins (shape alone cannot tell a box from its half-turn). Two
  // stages: every chosen hypothesis gets icp_coarse_iterations and is
  // scored; only the best one runs the rest (ICP was two thirds of a
  // recognition query when all four ran to the end).
  const int coarse = p.icp_coarse_iterations > 0
                         ? std::min(p.icp_coarse_iterations, p.icp_iterations)
                         : p.icp_iterations;
  double best_score = -1;
  for (std::size_t k = 0; k < chosen.size(); ++k) {
    RegistrationResult r = icp(b, t, hyps[chosen[k]].t, !six_dof, p, coarse, false);
    r.ransac_inliers = hyps[chosen[k]].inliers;
    double sc = 0, rm = 0;
    score(b, t, r.target_to_base, p.fitness_distance, &sc, &rm, false, p.colour_tolerance);
    if (k == 0 || (r.ok && (!best.ok || sc > best_score))) {
      best = r;
      best_score = sc;
    }
  }
  if (best.ok || best.reason == StopReason::kConverged) {
    const int done = best.iterations;
    const int inliers = best.ransac_inliers;
    if (best.reason == StopReason::kConverged) {
      score(b, t, best.target_to_base, p.fitness_distance, &best.fitness, &best.inlier_rmse);
    } else {
      best = icp(b, t, best.target_to_base, !six_dof, p, p.icp_iterations - done);
      best.iterations += done;
    }
    best.ransac_inliers = inliers;
  }
  if (!six_dof && best.ok && p.colour_tolerance > 0 && p.colour_yaw_sweep)
    yaw_sweep(b, t, p, &best);
  if (best.ok && p.colour_tolerance > 0 && p.test_half_turns)
    test_half_turns(b, t, six_dof, p, &best);
  best.ms_icp = ms_since(t0);
  best.ms_ransac = res.ms_ransac;
  best.used_6dof = six_dof;
  return best;
}

}  // namespace

Result<RegistrationResult> register_clouds(const PreparedCloud& base, const PreparedCloud& target,
                                           const RegistrationParams& params) {
  if (auto s = validate_registration(base, target, params); !s) return s.error();
  const auto& b = base.data();
  const auto& t = target.data();
  auto t0 = Clock::now();
  const auto matches = match_descriptors(b, t, params.matches_per_keypoint);
  const double ms_match = ms_since(t0);
  RegistrationResult res;
  if (params.mode == DofMode::kFull6Dof) {
    res = search(b, t, matches, true, params);
  } else {
    res = search(b, t, matches, false, params);
    if (params.mode == DofMode::kAuto && (!res.ok || res.fitness < params.fallback_fitness)) {
      RegistrationResult r6 = search(b, t, matches, true, params);
      r6.ms_ransac += res.ms_ransac;
      r6.ms_icp += res.ms_icp;
      // 6-DOF must clearly beat the gravity-aligned answer to replace it
      if (r6.ok && (!res.ok || r6.fitness > res.fitness + 0.05)) {
        res = r6;
      } else {
        res.ms_ransac = r6.ms_ransac;
        res.ms_icp = r6.ms_icp;
      }
    }
  }
  if (res.ok) {
    t0 = Clock::now();
    refine_fine(b, t, !res.used_6dof, params, &res);
    res.ms_icp += ms_since(t0);
  }
  res.ms_matching = ms_match;
  return res;
}

Result<RegistrationResult> refine_icp(const PreparedCloud& base, const PreparedCloud& target,
                                      const Eigen::Isometry3d& initial,
                                      const RegistrationParams& params) {
  if (auto s = validate_registration(base, target, params); !s) return s.error();
  if (!initial.matrix().allFinite())
    return make_error("invalid_argument", "initial transform is not finite", "initial");
  auto t0 = Clock::now();
  const bool four_dof = params.mode == DofMode::kGravity4Dof;
  RegistrationResult r = icp(base.data(), target.data(), initial, four_dof, params);
  if (r.ok) refine_fine(base.data(), target.data(), four_dof, params, &r);
  r.ms_icp = ms_since(t0);
  return r;
}

PointCloud transform_cloud(const PointCloud& cloud, const Eigen::Isometry3d& t) {
  PointCloud out = cloud;
  const Eigen::Matrix3f r = t.linear().cast<float>();
  const Eigen::Vector3f tr = t.translation().cast<float>();
  for (auto& p : out.points) {
    const Eigen::Vector3f q = r * Eigen::Vector3f(p.x, p.y, p.z) + tr;
    p.x = q.x();
    p.y = q.y();
    p.z = q.z();
  }
  return out;
}

PointCloud merge_clouds(const PointCloud& base, const PointCloud& target,
                        const Eigen::Isometry3d& target_to_base, double voxel) {
  const PointCloud moved = transform_cloud(target, target_to_base);
  const auto n = static_cast<Eigen::Index>(base.size() + moved.size());
  Eigen::Matrix3Xf xyz(3, n), rgb(3, n);
  Eigen::Index i = 0;
  for (const auto* c : {&base, &moved})
    for (const auto& p : c->points) {
      xyz.col(i) << p.x, p.y, p.z;
      rgb.col(i) << p.r, p.g, p.b;
      ++i;
    }
  Eigen::Matrix3Xf ox, oc;
  detail::voxel_downsample(xyz, rgb, static_cast<float>(voxel), &ox, &oc);
  PointCloud out;
  out.frame = base.frame;
  out.points.resize(static_cast<std::size_t>(ox.cols()));
  for (Eigen::Index j = 0; j < ox.cols(); ++j) {
    auto& p = out.points[static_cast<std::size_t>(j)];
    p.x = ox(0, j);
    p.y = ox(1, j);
    p.z = ox(2, j);
    p.r = static_cast<std::uint8_t>(std::clamp(std::lround(oc(0, j)), 0L, 255L));
    p.g = static_cast<std::uint8_t>(std::clamp(std::lround(oc(1, j)), 0L, 255L));
    p.b = static_cast<std::uint8_t>(std::clamp(std::lround(oc(2, j)), 0L, 255L));
  }
  return out;
}

}  // namespace grasplab::learning
