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

// FPFH (Rusu, Blodow & Beetz, ICRA 2009) on our kd-tree: the simplified
// point feature histogram (SPFH: theta, alpha, phi of the Darboux frame,
// 11 bins each, each sub-histogram in percent) of every point within radius
// (m) of a keypoint, computed once; per keypoint the mean of its neighbours'
// SPFH weighted by 1 / squared distance, each sub-histogram again in
// percent. This weighting (not the paper's SPFH(p) + 1/k sum 1/d) is what
// compute_fpfh (PCL 1.13) outputs: the two agree to float precision on the
// test clouds, so every threshold tuned on PCL's descriptor holds. Several
// times cheaper: no per-query allocation, no FLANN.
Eigen::MatrixXf compute_fpfh_own(const Eigen::Matrix3Xf& points, const Eigen::Matrix3Xf& normals,
                                 const KdIndex& index, const std::vector<int>& keypoints,
                                 float radius);

}  // namespace grasplab::learning::detail
