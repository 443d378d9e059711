// The only translation unit of learning/ that includes PCL headers.
#include "kd_index.hpp"

#include <pcl/features/fpfh.h>
#include <pcl/features/normal_3d.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace grasplab::learning::detail {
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

// A static, balanced kd-tree over an index permutation (median split on
// the widest axis); faster than FLANN for our small 3-D clouds because it
// allocates nothing per query.
struct KdIndex::Impl {
  Eigen::Matrix3Xf pts;
  std::vector<int> perm;           // tree order: node of range [lo, hi) is at mid
  std::vector<std::uint8_t> axis;  // split axis per tree slot

  void build(int lo, int hi) {
    if (hi - lo <= 1) return;
    Eigen::Vector3f mn = pts.col(perm[lo]), mx = mn;
    for (int i = lo + 1; i < hi; ++i) {
      mn = mn.cwiseMin(pts.col(perm[i]));
      mx = mx.cwiseMax(pts.col(perm[i]));
    }
    int a = 0;
    (mx - mn).maxCoeff(&a);
    const int mid = (lo + hi) / 2;
    std::nth_element(perm.begin() + lo, perm.begin() + mid, perm.begin() + hi,
                     [&](int u, int v) { return pts(a, u) < pts(a, v); });
    axis[mid] = static_cast<std::uint8_t>(a);
    build(lo, mid);
    build(mid + 1, hi);
  }

  void nearest(const Eigen::Vector3f& q, int lo, int hi, int* best, float* best_d2) const {
    if (lo >= hi) return;
    const int mid = (lo + hi) / 2;
    const int id = perm[mid];
    const float d2 = (pts.col(id) - q).squaredNorm();
    if (d2 < *best_d2) *best_d2 = d2, *best = id;
    if (hi - lo == 1) return;
    const int a = axis[mid];
    const float diff = q[a] - pts(a, id);
    if (diff < 0) {
      nearest(q, lo, mid, best, best_d2);
      if (diff * diff < *best_d2) nearest(q, mid + 1, hi, best, best_d2);
    } else {
      nearest(q, mid + 1, hi, best, best_d2);
      if (diff * diff < *best_d2) nearest(q, lo, mid, best, best_d2);
    }
  }

  // k nearest kept as a max-heap of (d2, id)
  void knn(const Eigen::Vector3f& q, int k, int lo, int hi,
           std::vector<std::pair<float, int>>* heap) const {
    if (lo >= hi) return;
    const int mid = (lo + hi) / 2;
    const int id = perm[mid];
    const float d2 = (pts.col(id) - q).squaredNorm();
    if (static_cast<int>(heap->size()) < k) {
      heap->emplace_back(d2, id);
      std::push_heap(heap->begin(), heap->end());
    } else if (d2 < heap->front().first) {
      std::pop_heap(heap->begin(), heap->end());
      heap->back() = {d2, id};
      std::push_heap(heap->begin(), heap->end());
    }
    if (hi - lo == 1) return;
    const int a = axis[mid];
    const float diff = q[a] - pts(a, id);
    const int first_lo = diff < 0 ? lo : mid + 1, first_hi = diff < 0 ? mid : hi;
    const int second_lo = diff < 0 ? mid + 1 : lo, second_hi = diff < 0 ? hi : mid;
    knn(q, k, first_lo, first_hi, heap);
    if (static_cast<int>(heap->size()) < k || diff * diff < heap->front().first)
      knn(q, k, second_lo, second_hi, heap);
  }

  void radius(const Eigen::Vector3f& q, float r2, int lo, int hi, std::vector<int>* idx,
              std::vector<float>* sq) const {
    if (lo >= hi) return;
    const int mid = (lo + hi) / 2;
    const int id = perm[mid];
    const float d2 = (pts.col(id) - q).squaredNorm();
    if (d2 <= r2) {
      idx->push_back(id);
      sq->push_back(d2);
    }
    if (hi - lo == 1) return;
    const int a = axis[mid];
    const float diff = q[a] - pts(a, id);
    if (diff < 0 || diff * diff <= r2) radius(q, r2, lo, mid, idx, sq);
    if (diff >= 0 || diff * diff <= r2) radius(q, r2, mid + 1, hi, idx, sq);
  }
};

KdIndex::KdIndex() = default;
KdIndex::KdIndex(const Eigen::Matrix3Xf& points) {
  if (points.cols() == 0) return;
  impl_ = std::make_unique<Impl>();
  impl_->pts = points;
  impl_->perm.resize(static_cast<std::size_t>(points.cols()));
  std::iota(impl_->perm.begin(), impl_->perm.end(), 0);
  impl_->axis.assign(impl_->perm.size(), 0);
  impl_->build(0, static_cast<int>(points.cols()));
}
KdIndex::~KdIndex() = default;
KdIndex::KdIndex(KdIndex&&) noexcept = default;
KdIndex& KdIndex::operator=(KdIndex&&) noexcept = default;

bool KdIndex::empty() const {
  return impl_ == nullptr;
}

int KdIndex::nearest(const Eigen::Vector3f& p, float* sq_dist) const {
  if (!impl_) return -1;
  int best = -1;
  float bd = std::numeric_limits<float>::infinity();
  impl_->nearest(p, 0, static_cast<int>(impl_->perm.size()), &best, &bd);
  if (sq_dist) *sq_dist = bd;
  return best;
}

void KdIndex::knn(const Eigen::Vector3f& p, int k, std::vector<int>* idx,
                  std::vector<float>* sq) const {
  idx->clear();
  sq->clear();
  if (!impl_ || k <= 0) return;
  std::vector<std::pair<float, int>> heap;
  heap.reserve(static_cast<std::size_t>(k));
  impl_->knn(p, k, 0, static_cast<int>(impl_->perm.size()), &heap);
  std::sort_heap(heap.begin(), heap.end());
  for (const auto& [d, i] : heap) {
    idx->push_back(i);
    sq->push_back(d);
  }
}

void KdIndex::radius(const Eigen::Vector3f& p, float r, std::vector<int>* idx,
                     std::vector<float>* sq) const {
  idx->clear();
  sq->clear();
  if (!impl_) return;
  impl_->radius(p, r * r, 0, static_cast<int>(impl_->perm.size()), idx, sq);
}

Eigen::Matrix3Xf estimate_normals(const Eigen::Matrix3Xf& points, float radius) {
  Eigen::Matrix3Xf out(3, points.cols());
  if (points.cols() == 0) return out;
  auto cloud = to_pcl(points);
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(cloud);
  auto tree = pcl::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
  ne.setSearchMethod(tree);
  ne.setRadiusSearch(radius);
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);
  const Eigen::Vector3f centroid = points.rowwise().mean();
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    Eigen::Vector3f n(normals[i].normal_x, normals[i].normal_y, normals[i].normal_z);
    if (!n.allFinite() || n.norm() < 0.5f) n = Eigen::Vector3f::UnitZ();
    // orient away from the centroid: consistent for convex-ish objects, for
    // single views and merged models alike
    if (n.dot(points.col(i) - centroid) < 0) n = -n;
    out.col(i) = n.normalized();
  }
  return out;
}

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

}  // namespace grasplab::learning::detail
