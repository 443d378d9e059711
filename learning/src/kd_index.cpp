// Nearest-neighbour index, normals and FPFH descriptors of learning/; the
// only translation unit of learning/ that includes PCL headers (FPFH).
#include "kd_index.hpp"

#include <pcl/features/fpfh.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace grasplab::learning::detail {

// A static, balanced kd-tree (median split on the widest axis) with leaf
// buckets; faster than FLANN for our small 3-D clouds because it allocates
// nothing per query. Points are stored in tree order so a search walks
// contiguous memory; `ids` maps tree order back to the caller's indices.
struct KdIndex::Impl {
  static constexpr int kLeaf = 8;  // points per leaf bucket
  Eigen::Matrix3Xf pts;            // tree order
  std::vector<int> ids;            // tree slot -> original index
  std::vector<float> split;        // split value per inner node (at its mid slot)
  std::vector<std::uint8_t> axis;  // split axis per inner node

  void build(Eigen::Matrix3Xf& src, std::vector<int>& perm, int lo, int hi) {
    if (hi - lo <= kLeaf) return;
    Eigen::Vector3f mn = src.col(perm[lo]), mx = mn;
    for (int i = lo + 1; i < hi; ++i) {
      mn = mn.cwiseMin(src.col(perm[i]));
      mx = mx.cwiseMax(src.col(perm[i]));
    }
    int a = 0;
    (mx - mn).maxCoeff(&a);
    const int mid = (lo + hi) / 2;
    std::nth_element(perm.begin() + lo, perm.begin() + mid, perm.begin() + hi,
                     [&](int u, int v) { return src(a, u) < src(a, v); });
    axis[mid] = static_cast<std::uint8_t>(a);
    split[mid] = src(a, perm[mid]);
    build(src, perm, lo, mid);
    build(src, perm, mid, hi);
  }

  // Subtree [lo, hi): inner nodes split at mid into [lo, mid) and [mid, hi).
  void nearest(const Eigen::Vector3f& q, int lo, int hi, int* best, float* best_d2) const {
    if (hi - lo <= kLeaf) {
      for (int i = lo; i < hi; ++i) {
        const float d2 = (pts.col(i) - q).squaredNorm();
        if (d2 < *best_d2) *best_d2 = d2, *best = i;
      }
      return;
    }
    const int mid = (lo + hi) / 2;
    const float diff = q[axis[mid]] - split[mid];
    if (diff < 0) {
      nearest(q, lo, mid, best, best_d2);
      if (diff * diff < *best_d2) nearest(q, mid, hi, best, best_d2);
    } else {
      nearest(q, mid, hi, best, best_d2);
      if (diff * diff < *best_d2) nearest(q, lo, mid, best, best_d2);
    }
  }

  // k nearest kept as a max-heap of (d2, slot)
  void knn(const Eigen::Vector3f& q, int k, int lo, int hi,
           std::vector<std::pair<float, int>>* heap) const {
    if (hi - lo <= kLeaf) {
      for (int i = lo; i < hi; ++i) {
        const float d2 = (pts.col(i) - q).squaredNorm();
        if (static_cast<int>(heap->size()) < k) {
          heap->emplace_back(d2, i);
          std::push_heap(heap->begin(), heap->end());
        } else if (d2 < heap->front().first) {
          std::pop_heap(heap->begin(), heap->end());
          heap->back() = {d2, i};
          std::push_heap(heap->begin(), heap->end());
        }
      }
      return;
    }
    const int mid = (lo + hi) / 2;
    const float diff = q[axis[mid]] - split[mid];
    const int first_lo = diff < 0 ? lo : mid, first_hi = diff < 0 ? mid : hi;
    const int second_lo = diff < 0 ? mid : lo, second_hi = diff < 0 ? hi : mid;
    knn(q, k, first_lo, first_hi, heap);
    if (static_cast<int>(heap->size()) < k || diff * diff < heap->front().first)
      knn(q, k, second_lo, second_hi, heap);
  }

  void radius(const Eigen::Vector3f& q, float r2, int lo, int hi, std::vector<int>* idx,
              std::vector<float>* sq) const {
    if (hi - lo <= kLeaf) {
      for (int i = lo; i < hi; ++i) {
        const float d2 = (pts.col(i) - q).squaredNorm();
        if (d2 <= r2) {
          idx->push_back(ids[static_cast<std::size_t>(i)]);
          sq->push_back(d2);
        }
      }
      return;
    }
    const int mid = (lo + hi) / 2;
    const float diff = q[axis[mid]] - split[mid];
    if (diff < 0 || diff * diff <= r2) radius(q, r2, lo, mid, idx, sq);
    if (diff >= 0 || diff * diff <= r2) radius(q, r2, mid, hi, idx, sq);
  }
};

KdIndex::KdIndex() = default;
KdIndex::KdIndex(const Eigen::Matrix3Xf& points) {
  if (points.cols() == 0) return;
  impl_ = std::make_unique<Impl>();
  const auto n = static_cast<std::size_t>(points.cols());
  Eigen::Matrix3Xf src = points;
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  impl_->axis.assign(n, 0);
  impl_->split.assign(n, 0.0f);
  impl_->build(src, perm, 0, static_cast<int>(n));
  impl_->pts.resize(3, points.cols());
  for (std::size_t i = 0; i < n; ++i)
    impl_->pts.col(static_cast<Eigen::Index>(i)) = src.col(perm[i]);
  impl_->ids = std::move(perm);
}
KdIndex::~KdIndex() = default;
KdIndex::KdIndex(KdIndex&&) noexcept = default;
KdIndex& KdIndex::operator=(KdIndex&&) noexcept = default;

bool KdIndex::empty() const {
  return impl_ == nullptr;
}

int KdIndex::nearest(const Eigen::Vector3f& p, float* sq_dist) const {
  return nearest_within(p, std::numeric_limits<float>::infinity(), sq_dist);
}

int KdIndex::nearest_within(const Eigen::Vector3f& p, float max_sq_dist, float* sq_dist) const {
  if (!impl_) return -1;
  int best = -1;
  float bd = max_sq_dist;
  impl_->nearest(p, 0, static_cast<int>(impl_->ids.size()), &best, &bd);
  if (sq_dist) *sq_dist = bd;
  return best < 0 ? -1 : impl_->ids[static_cast<std::size_t>(best)];
}

void KdIndex::knn(const Eigen::Vector3f& p, int k, std::vector<int>* idx,
                  std::vector<float>* sq) const {
  idx->clear();
  sq->clear();
  if (!impl_ || k <= 0) return;
  std::vector<std::pair<float, int>> heap;
  heap.reserve(static_cast<std::size_t>(k));
  impl_->knn(p, k, 0, static_cast<int>(impl_->ids.size()), &heap);
  std::sort_heap(heap.begin(), heap.end());
  for (const auto& [d, i] : heap) {
    idx->push_back(impl_->ids[static_cast<std::size_t>(i)]);
    sq->push_back(d);
  }
}

void KdIndex::radius(const Eigen::Vector3f& p, float r, std::vector<int>* idx,
                     std::vector<float>* sq) const {
  idx->clear();
  sq->clear();
  if (!impl_) return;
  impl_->radius(p, r * r, 0, static_cast<int>(impl_->ids.size()), idx, sq);
}

Eigen::Matrix3Xf estimate_normals(const Eigen::Matrix3Xf& points, const KdIndex& index,
                                  float radius) {
  Eigen::Matrix3Xf out(3, points.cols());
  if (points.cols() == 0) return out;
  const Eigen::Vector3f centroid = points.rowwise().mean();
  std::vector<int> nb;
  std::vector<float> sq;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    index.radius(points.col(i), radius, &nb, &sq);
    Eigen::Vector3f n = Eigen::Vector3f::UnitZ();
    if (nb.size() >= 3) {
      // smallest principal direction of the neighbourhood (centred in
      // double: float cancellation hurts at 1 m from the origin)
      Eigen::Vector3d m = Eigen::Vector3d::Zero();
      for (int j : nb) m += points.col(j).cast<double>();
      m /= static_cast<double>(nb.size());
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (int j : nb) {
        const Eigen::Vector3d d = points.col(j).cast<double>() - m;
        cov += d * d.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(cov);
      const Eigen::Vector3f e = es.eigenvectors().col(0).cast<float>();
      if (e.allFinite() && e.norm() > 0.5f) n = e.normalized();
    }
    // orient away from the centroid: consistent for convex-ish objects, for
    // single views and merged models alike
    if (n.dot(points.col(i) - centroid) < 0) n = -n;
    out.col(i) = n;
  }
  return out;
}

namespace {

pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const Eigen::Matrix3Xf& pts) {
  auto c = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  c->resize(pts.cols());
  for (Eigen::Index i = 0; i < pts.cols(); ++i) {
    (*c)[i].x = pts(0, i);
    (*c)[i].y = pts(1, i);
    (*c)[i].z = pts(2, i);
  }
  c->width = static_cast<std::uint32_t>(pts.cols());
  c->height = 1;
  c->is_dense = true;
  return c;
}

}  // namespace

Eigen::MatrixXf compute_fpfh(const Eigen::Matrix3Xf& points, const Eigen::Matrix3Xf& normals,
                             const std::vector<int>& keypoints, float radius) {
  Eigen::MatrixXf out = Eigen::MatrixXf::Zero(33, static_cast<Eigen::Index>(keypoints.size()));
  if (keypoints.empty()) return out;
  auto cloud = to_pcl(points);
  auto ncloud = pcl::make_shared<pcl::PointCloud<pcl::Normal>>();
  ncloud->resize(normals.cols());
  for (Eigen::Index i = 0; i < normals.cols(); ++i) {
    (*ncloud)[i].normal_x = normals(0, i);
    (*ncloud)[i].normal_y = normals(1, i);
    (*ncloud)[i].normal_z = normals(2, i);
  }
  auto kp = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  for (int k : keypoints) kp->push_back((*cloud)[k]);
  pcl::FPFHEstimation<pcl::PointXYZ, pcl::Normal, pcl::FPFHSignature33> fe;
  fe.setInputCloud(kp);
  fe.setSearchSurface(cloud);
  fe.setInputNormals(ncloud);
  auto tree = pcl::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
  fe.setSearchMethod(tree);
  fe.setRadiusSearch(radius);
  pcl::PointCloud<pcl::FPFHSignature33> feats;
  fe.compute(feats);
  for (std::size_t k = 0; k < feats.size() && k < keypoints.size(); ++k) {
    for (int b = 0; b < 33; ++b) {
      float v = feats[k].histogram[b];
      out(b, static_cast<Eigen::Index>(k)) = std::isfinite(v) ? v : 0.0f;
    }
  }
  return out;
}

namespace {

constexpr int kBins = 11;  // per feature: alpha, phi, theta
constexpr float kPi = 3.14159265358979f;

// Bin of f in [lo, hi] among kBins.
int bin_of(float f, float lo, float hi) {
  const int b = static_cast<int>(std::floor(static_cast<float>(kBins) * (f - lo) / (hi - lo)));
  return std::clamp(b, 0, kBins - 1);
}

// Adds the pair features of (p, n) and its neighbour (q, m) to h (33 bins:
// theta, alpha, phi). Source = the point whose normal makes the smaller
// angle with the line between them; with d the unit line from source to
// target, Darboux frame u = n_s, v = d x u, w = u x v;
// alpha = v . n_t, phi = u . d, theta = atan2(w . n_t, u . n_t).
void add_pair(const Eigen::Vector3f& p, const Eigen::Vector3f& n, const Eigen::Vector3f& q,
              const Eigen::Vector3f& m, float* h) {
  Eigen::Vector3f d = q - p;
  const float len = d.norm();
  if (len <= 0) return;
  d /= len;
  const float cs = n.dot(d), ct = m.dot(d);
  Eigen::Vector3f u = n, nt = m;
  float phi = cs;
  if (std::abs(ct) > std::abs(cs)) {  // the neighbour's normal is closer to the line
    u = m;
    nt = n;
    d = -d;
    phi = -ct;
  }
  Eigen::Vector3f v = d.cross(u);
  const float vn = v.norm();
  if (vn <= 1e-12f) return;  // normal along the line: frame undefined
  v /= vn;
  const Eigen::Vector3f w = u.cross(v);
  const float alpha = v.dot(nt);
  const float theta = std::atan2(w.dot(nt), u.dot(nt));
  ++h[bin_of(theta, -kPi, kPi)];
  ++h[kBins + bin_of(alpha, -1, 1)];
  ++h[2 * kBins + bin_of(phi, -1, 1)];
}

// Scales each of the three sub-histograms of h (33 bins) to sum to 100.
void to_percent(float* h) {
  for (int f = 0; f < 3; ++f) {
    float s = 0;
    for (int b = 0; b < kBins; ++b) s += h[f * kBins + b];
    if (s <= 0) continue;
    for (int b = 0; b < kBins; ++b) h[f * kBins + b] *= 100.0f / s;
  }
}

}  // namespace

Eigen::MatrixXf compute_fpfh_own(const Eigen::Matrix3Xf& points, const Eigen::Matrix3Xf& normals,
                                 const KdIndex& index, const std::vector<int>& keypoints,
                                 float radius) {
  const auto k = static_cast<Eigen::Index>(keypoints.size());
  Eigen::MatrixXf out = Eigen::MatrixXf::Zero(3 * kBins, k);
  if (k == 0) return out;
  const Eigen::Index n = points.cols();
  // SPFH of every point within radius of a keypoint, computed on demand once
  Eigen::MatrixXf spfh(3 * kBins, n);
  std::vector<std::uint8_t> done(static_cast<std::size_t>(n), 0);
  std::vector<int> nb, nb2;
  std::vector<float> sq, sq2;
  auto spfh_of = [&](int i) {
    if (done[static_cast<std::size_t>(i)]) return;
    done[static_cast<std::size_t>(i)] = 1;
    float* h = spfh.col(i).data();
    std::fill(h, h + 3 * kBins, 0.0f);
    index.radius(points.col(i), radius, &nb2, &sq2);
    const Eigen::Vector3f p = points.col(i), np = normals.col(i);
    for (int j : nb2)
      if (j != i) add_pair(p, np, points.col(j), normals.col(j), h);
    to_percent(h);
  };
  float acc[3 * kBins];
  for (Eigen::Index c = 0; c < k; ++c) {
    const int i = keypoints[static_cast<std::size_t>(c)];
    index.radius(points.col(i), radius, &nb, &sq);
    std::fill(acc, acc + 3 * kBins, 0.0f);
    for (std::size_t a = 0; a < nb.size(); ++a) {
      const int j = nb[a];
      if (j == i || sq[a] <= 0) continue;
      spfh_of(j);
      const float w = 1.0f / sq[a];  // 1 / squared distance (m^-2)
      for (int b = 0; b < 3 * kBins; ++b) acc[b] += w * spfh(b, j);
    }
    to_percent(acc);
    for (int b = 0; b < 3 * kBins; ++b) out(b, c) = acc[b];
  }
  return out;
}

}  // namespace grasplab::learning::detail
