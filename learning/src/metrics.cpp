// Merge metrics (paper eq. 1-7).
#include "grasplab/learning/metrics.hpp"

#include <cmath>

#include "prepared_data.hpp"

namespace grasplab::learning {
namespace {

struct Stats {
  double mean = 0, sd = 0;
};
Stats intensity_stats(const Eigen::Matrix3Xf& rgb) {
  Stats s;
  const Eigen::Index n = rgb.cols();
  if (n == 0) return s;
  const Eigen::ArrayXd v = rgb.cast<double>().colwise().sum().transpose().array();
  s.mean = v.mean();
  s.sd = std::sqrt((v - s.mean).square().mean());
  return s;
}

void to_arrays(const PointCloud& c, Eigen::Matrix3Xf* xyz, Eigen::Matrix3Xf* rgb) {
  xyz->resize(3, static_cast<Eigen::Index>(c.size()));
  rgb->resize(3, static_cast<Eigen::Index>(c.size()));
  for (std::size_t i = 0; i < c.size(); ++i) {
    const auto& p = c.points[i];
    xyz->col(static_cast<Eigen::Index>(i)) << p.x, p.y, p.z;
    rgb->col(static_cast<Eigen::Index>(i)) << p.r, p.g, p.b;
  }
}

// Eq. 1-3 given, for each base point, its nearest R point (index, distance).
template <class Nearest>
void shape_and_colour(const Eigen::Matrix3Xf& bxyz, const Eigen::Matrix3Xf& brgb,
                      const Eigen::Matrix3Xf& rrgb, double delta, Nearest&& nearest,
                      MergeMetrics* m) {
  const Eigen::Index n = bxyz.cols();
  double dsum = 0, csum = 0;
  int overlap = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    float sq = 0;
    const int j = nearest(i, &sq);
    if (j < 0) continue;
    const double d = std::sqrt(static_cast<double>(sq));
    dsum += d;
    if (d < delta) {
      ++overlap;
      csum += (brgb.col(i) - rrgb.col(j)).cast<double>().norm();
    }
  }
  m->overlap = n > 0 ? static_cast<double>(overlap) / static_cast<double>(n) : 0;
  m->distance_error = n > 0 ? dsum / static_cast<double>(n) : 0;
  m->colour_error = overlap > 0 ? csum / overlap : kMaxColourDistance;
}

}  // namespace

MergeMetrics MergeMetrics::from_vector(const std::array<double, kCount>& v) {
  return {v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
}

const std::array<const char*, MergeMetrics::kCount>& MergeMetrics::names() {
  static const std::array<const char*, kCount> n = {
      "overlap",         "distance_error", "colour_error", "colour_avg_diff",
      "colour_dev_diff", "size_diff",      "spread_diff"};
  return n;
}

double cloud_diameter(const PointCloud& cloud) {
  Eigen::Matrix3Xf xyz, rgb;
  to_arrays(cloud, &xyz, &rgb);
  return detail::exact_diameter(xyz);
}

Result<MergeMetrics> compute_merge_metrics(const PointCloud& base, const PointCloud& target,
                                           const PointCloud& registered, double delta) {
  if (!(delta > 0 && delta <= 1))
    return make_error("invalid_argument", "delta must be in (0, 1] m", "delta");
  if (auto s = validate_cloud(base, kMaxCloudPoints, "base"); !s) return s.error();
  if (auto s = validate_cloud(target, kMaxCloudPoints, "target"); !s) return s.error();
  if (auto s = validate_cloud(registered, kMaxCloudPoints, "registered"); !s) return s.error();
  if (registered.size() != target.size())
    return make_error("invalid_argument", "registered cloud must have the target's points",
                      "registered");
  Eigen::Matrix3Xf bx, bc, tx, tc, rx, rc;
  to_arrays(base, &bx, &bc);
  to_arrays(target, &tx, &tc);
  to_arrays(registered, &rx, &rc);
  MergeMetrics m;
  detail::KdIndex index(rx);
  shape_and_colour(
      bx, bc, rc, delta, [&](Eigen::Index i, float* sq) { return index.nearest(bx.col(i), sq); },
      &m);
  const Stats sb = intensity_stats(bc), st = intensity_stats(tc);
  m.colour_avg_diff = std::abs(sb.mean - st.mean);
  m.colour_dev_diff = std::abs(sb.sd - st.sd);
  m.size_diff = std::abs(static_cast<double>(base.size()) - static_cast<double>(target.size()));
  m.spread_diff = std::abs(detail::exact_diameter(bx) - detail::exact_diameter(tx));
  return m;
}

MergeMetrics compute_merge_metrics(const PreparedCloud& base, const PreparedCloud& target,
                                   const Eigen::Isometry3d& target_to_base, double delta) {
  MergeMetrics m;
  if (!base.valid() || !target.valid()) return m;
  const auto& b = base.data();
  const auto& t = target.data();
  // nn(b, R) == nn(X^-1 b, T): query T's cached tree with base points
  // moved into T's frame instead of building a tree over R
  const Eigen::Isometry3f inv = target_to_base.inverse().cast<float>();
  shape_and_colour(
      b.xyz, b.rgb, t.rgb, delta,
      [&](Eigen::Index i, float* sq) { return t.index.nearest(inv * b.xyz.col(i), sq); }, &m);
  m.colour_avg_diff = std::abs(b.intensity_mean - t.intensity_mean);
  m.colour_dev_diff = std::abs(b.intensity_std - t.intensity_std);
  m.size_diff = std::abs(static_cast<double>(b.xyz.cols()) - static_cast<double>(t.xyz.cols()));
  m.spread_diff = std::abs(b.spread - t.spread);
  return m;
}

}  // namespace grasplab::learning
