// Cloud helpers shared by registration, metrics and the model builder:
// voxel downsampling and the exact diameter.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>

#include "prepared_data.hpp"

namespace grasplab::learning::detail {
namespace {

struct CellKey {
  std::int64_t x, y, z;
  bool operator==(const CellKey&) const = default;
};
struct CellHash {
  std::size_t operator()(const CellKey& k) const {
    return static_cast<std::size_t>(k.x * 73856093LL ^ k.y * 19349663LL ^ k.z * 83492791LL);
  }
};

}  // namespace

void voxel_downsample(const Eigen::Matrix3Xf& xyz, const Eigen::Matrix3Xf& rgb, float leaf,
                      Eigen::Matrix3Xf* out_xyz, Eigen::Matrix3Xf* out_rgb) {
  struct Acc {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    int n = 0;
    std::size_t order = 0;
  };
  std::unordered_map<CellKey, Acc, CellHash> cells;
  cells.reserve(static_cast<std::size_t>(xyz.cols()));
  for (Eigen::Index i = 0; i < xyz.cols(); ++i) {
    CellKey k{static_cast<std::int64_t>(std::floor(xyz(0, i) / leaf)),
              static_cast<std::int64_t>(std::floor(xyz(1, i) / leaf)),
              static_cast<std::int64_t>(std::floor(xyz(2, i) / leaf))};
    auto [it, inserted] = cells.try_emplace(k);
    if (inserted) it->second.order = cells.size() - 1;
    it->second.p += xyz.col(i).cast<double>();
    it->second.c += rgb.col(i).cast<double>();
    ++it->second.n;
  }
  out_xyz->resize(3, static_cast<Eigen::Index>(cells.size()));
  out_rgb->resize(3, static_cast<Eigen::Index>(cells.size()));
  // keep first-seen order so results do not depend on hash layout
  for (const auto& [k, a] : cells) {
    const auto col = static_cast<Eigen::Index>(a.order);
    out_xyz->col(col) = (a.p / a.n).cast<float>();
    out_rgb->col(col) = (a.c / a.n).cast<float>();
  }
}

double exact_diameter(const Eigen::Matrix3Xf& xyz) {
  const Eigen::Index n = xyz.cols();
  if (n < 2) return 0.0;
  const Eigen::Matrix3Xd p = xyz.cast<double>();

  // lower bound: extreme points along the 13 directions of a 3x3x3 stencil
  // and the three principal axes
  std::vector<Eigen::Vector3d> dirs;
  for (int a = -1; a <= 1; ++a)
    for (int b = -1; b <= 1; ++b)
      for (int c = -1; c <= 1; ++c) {
        if (a > 0 || (a == 0 && b > 0) || (a == 0 && b == 0 && c >= 0)) continue;
        dirs.push_back(Eigen::Vector3d(a, b, c).normalized());
      }
  const Eigen::Vector3d mean = p.rowwise().mean();
  const Eigen::Matrix3d cov = (p.colwise() - mean) * (p.colwise() - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  for (int i = 0; i < 3; ++i) dirs.push_back(es.eigenvectors().col(i));
  std::vector<Eigen::Index> cand;
  for (const auto& d : dirs) {
    Eigen::Index imin = 0, imax = 0;
    const Eigen::RowVectorXd proj = d.transpose() * p;
    proj.minCoeff(&imin);
    proj.maxCoeff(&imax);
    cand.push_back(imin);
    cand.push_back(imax);
  }
  double best2 = 0;
  for (std::size_t i = 0; i < cand.size(); ++i)
    for (std::size_t j = i + 1; j < cand.size(); ++j)
      best2 = std::max(best2, (p.col(cand[i]) - p.col(cand[j])).squaredNorm());

  // cells of ~1/12 of the largest extent, each with the tight box of its points
  const Eigen::Vector3d lo = p.rowwise().minCoeff(), hi = p.rowwise().maxCoeff();
  const double h = std::max((hi - lo).maxCoeff() / 12.0, 1e-9);
  std::unordered_map<CellKey, int, CellHash> cell_of;
  std::vector<std::vector<Eigen::Index>> members;
  std::vector<Eigen::AlignedBox3d> boxes;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d q = (p.col(i) - lo) / h;
    CellKey k{static_cast<std::int64_t>(q.x()), static_cast<std::int64_t>(q.y()),
              static_cast<std::int64_t>(q.z())};
    auto [it, inserted] = cell_of.try_emplace(k, static_cast<int>(members.size()));
    if (inserted) {
      members.emplace_back();
      boxes.emplace_back();
    }
    members[it->second].push_back(i);
    boxes[it->second].extend(p.col(i));
  }
  // branch and bound over cell pairs: only pairs whose farthest-corner
  // distance beats the current bound are compared point by point
  const std::size_t cells = members.size();
  for (std::size_t a = 0; a < cells; ++a) {
    for (std::size_t b = a; b < cells; ++b) {
      const Eigen::Vector3d span =
          (boxes[b].max() - boxes[a].min()).cwiseMax(boxes[a].max() - boxes[b].min());
      if (span.squaredNorm() <= best2) continue;
      for (Eigen::Index i : members[a])
        for (Eigen::Index j : members[b])
          best2 = std::max(best2, (p.col(i) - p.col(j)).squaredNorm());
    }
  }
  return std::sqrt(best2);
}

double lowest_moved_z(const Eigen::Matrix3Xf& xyz, const Eigen::Isometry3d& x) {
  if (xyz.cols() == 0) return 0;
  // z of R p + t is the third row of R dotted with p, plus t.z
  const Eigen::RowVector3f rz = x.linear().row(2).cast<float>();
  return static_cast<double>((rz * xyz).minCoeff()) + x.translation().z();
}

}  // namespace grasplab::learning::detail
