// Geometric baseline planner.
#include "grasplab/learning/baseline_planner.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "grasplab/learning/registration.hpp"

namespace grasplab::learning {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d tool_frame(const Eigen::Vector3d& origin, const Eigen::Vector3d& approach,
                             const Eigen::Vector3d& closing) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d x = approach.normalized();
  const Eigen::Vector3d y = (closing - closing.dot(x) * x).normalized();
  t.linear().col(0) = x;
  t.linear().col(1) = y;
  t.linear().col(2) = x.cross(y);
  t.translation() = origin;
  return t;
}

// Width along the tool y axis of the points inside the finger band, and
// whether any point would be in the palm region.
void measure(const std::vector<Eigen::Vector3d>& pts, const Eigen::Isometry3d& tool,
             const BaselineParams& p, double* width, bool* palm_hit, int* band) {
  const Eigen::Isometry3d inv = tool.inverse();
  double lo = 1e9, hi = -1e9;
  *palm_hit = false;
  *band = 0;
  for (const auto& w : pts) {
    const Eigen::Vector3d q = inv * w;  // x along approach, y closing, z pad width
    if (std::abs(q.z()) > 0.5 * p.finger_width) continue;
    if (q.x() < -p.finger_length) {
      *palm_hit = true;
      continue;
    }
    if (q.x() > 0.5 * p.finger_width) continue;  // beyond the fingertips: not between the pads
    lo = std::min(lo, q.y());
    hi = std::max(hi, q.y());
    ++*band;
  }
  *width = *band > 0 ? hi - lo : 0;
}

}  // namespace

Result<std::vector<BaselineGrasp>> plan_geometric_grasps(const PointCloud& cloud,
                                                         const BaselineParams& params) {
  if (auto s = validate_cloud(cloud); !s) return s.error();
  if (!(params.max_opening > 0 && params.max_opening < 0.5))
    return make_error("invalid_argument", "max_opening must be in (0, 0.5) m", "max_opening");
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(cloud.size());
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  double top = -1e9;
  for (const auto& p : cloud.points) {
    pts.emplace_back(p.x, p.y, p.z);
    c += pts.back();
    top = std::max(top, static_cast<double>(p.z));
  }
  c /= static_cast<double>(pts.size());
  // horizontal principal axes
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector2d d = (p - c).head<2>();
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  const Eigen::Vector3d minor(es.eigenvectors()(0, 0), es.eigenvectors()(1, 0), 0);
  const Eigen::Vector3d major(es.eigenvectors()(0, 1), es.eigenvectors()(1, 1), 0);

  std::vector<BaselineGrasp> out;
  auto consider = [&](const Eigen::Isometry3d& tool, const char* kind, double bonus) {
    double width = 0;
    bool palm = false;
    int band = 0;
    measure(pts, tool, params, &width, &palm, &band);
    if (band < 3 || palm) return;
    const double need = width + 2 * params.finger_clearance;
    if (need > params.max_opening) return;
    BaselineGrasp g;
    g.pose = tool;
    g.width = width;
    g.kind = kind;
    g.score = (params.max_opening - need) / params.max_opening + bonus;
    out.push_back(g);
  };
  // top-down grasps across each horizontal axis
  const double bottom = [&] {
    double b = 1e9;
    for (const auto& p : pts) b = std::min(b, p.z());
    return b;
  }();
  const double depth = std::min(params.grasp_depth, 0.5 * (top - bottom));
  const Eigen::Vector3d top_origin(c.x(), c.y(), top - depth);
  for (const auto& axis : {minor, major})
    consider(tool_frame(top_origin, -Eigen::Vector3d::UnitZ(), axis), "top", 0.1);
  // side grasps from the robot's side, closing horizontally
  const double bearing = std::atan2(c.y(), c.x());
  const double z = std::max(bottom + 0.5 * (top - bottom), bottom + 0.015);
  for (double off : {0.0, -kPi / 8, kPi / 8, -kPi / 4, kPi / 4}) {
    const Eigen::Vector3d approach(std::cos(bearing + off), std::sin(bearing + off), 0);
    const Eigen::Vector3d closing = Eigen::Vector3d::UnitZ().cross(approach);
    consider(tool_frame(Eigen::Vector3d(c.x(), c.y(), z), approach, closing), "side", 0.0);
  }
  std::sort(out.begin(), out.end(),
            [](const BaselineGrasp& a, const BaselineGrasp& b) { return a.score > b.score; });
  if (out.size() > params.max_grasps) out.resize(params.max_grasps);
  return out;
}

}  // namespace grasplab::learning
