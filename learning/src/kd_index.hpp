// Internal: 3-D nearest-neighbour index over float points (a static kd-tree),
// plus normal estimation on it (our own loop: PCL's estimator allocated per
// query) and FPFH (PCL; only kd_index.cpp includes PCL headers).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

namespace grasplab::learning::detail {

class KdIndex {
 public:
  KdIndex();
  explicit KdIndex(const Eigen::Matrix3Xf& points);
  ~KdIndex();
  KdIndex(KdIndex&&) noexcept;
  KdIndex& operator=(KdIndex&&) noexcept;

  bool empty() const;
  // Nearest point: index and squared distance (m^2); index -1 when empty.
  int nearest(const Eigen::Vector3f& p, float* sq_dist) const;
  // Nearest point closer than sqrt(max_sq_dist) (m); -1 (and *sq_dist =
  // max_sq_dist) when there is none. Much cheaper than nearest() for query
  // points far from the cloud (ICP pairs, fitness), which it prunes early.
  int nearest_within(const Eigen::Vector3f& p, float max_sq_dist, float* sq_dist) const;
  // k nearest (k clipped to size), sorted by distance.
  void knn(const Eigen::Vector3f& p, int k, std::vector<int>* idx, std::vector<float>* sq) const;
  // All points within radius (m).
  void radius(const Eigen::Vector3f& p, float r, std::vector<int>* idx,
              std::vector<float>* sq) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Normals by PCA over the radius (m) neighbourhood (index = KdIndex over
// points), oriented away from the cloud centroid. Points with < 3
// neighbours get the normal (0, 0, 1).
Eigen::Matrix3Xf estimate_normals(const Eigen::Matrix3Xf& points, const KdIndex& index,
                                  float radius);

// FPFH (33 bins, PCL) at the given keypoint indices, over the full cloud.
// Columns are keypoints; non-finite results become zeros.
Eigen::MatrixXf compute_fpfh(const Eigen::Matrix3Xf& points, const Eigen::Matrix3Xf& normals,
                             const std::vector<int>& keypoints, float radius);

}  // namespace grasplab::learning::detail
