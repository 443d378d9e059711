// Internal: what a PreparedCloud caches, and shared cloud helpers.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/learning/registration.hpp"
#include "kd_index.hpp"

namespace grasplab::learning {

struct PreparedCloud::Data {
  std::string frame;
  std::size_t source_size = 0;
  Eigen::Matrix3Xf xyz;         // filtered points (m)
  Eigen::Matrix3Xf rgb;         // colours in [0, 255]
  Eigen::Matrix3Xf normals;     // unit normals
  detail::KdIndex index;        // over xyz
  std::vector<int> keypoints;   // indices into xyz
  Eigen::MatrixXf descriptors;  // (33 FPFH + 6 colour) x keypoints
  Eigen::VectorXf descriptor_sqnorm;
  Eigen::AlignedBox3d bounds;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d colour_mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d colour_std = Eigen::Vector3d::Zero();
  double intensity_mean = 0, intensity_std = 0;
  double spread = 0;
  Eigen::Vector3d extent_sorted = Eigen::Vector3d::Zero();
  PrepareTimes times;
};

namespace detail {

// Voxel-grid downsampling: one point per occupied cell at the mean position
// and mean colour of its points. Output order is deterministic.
void voxel_downsample(const Eigen::Matrix3Xf& xyz, const Eigen::Matrix3Xf& rgb, float leaf,
                      Eigen::Matrix3Xf* out_xyz, Eigen::Matrix3Xf* out_rgb);

// Exact diameter (largest pairwise distance, m) without an all-pairs loop:
// a lower bound from extreme points along 26+ directions, then only points
// whose farthest bounding-box corner (axis-aligned and principal-axes boxes)
// exceeds that bound can be an endpoint; those are compared pairwise. Exact
// for every input; worst case quadratic in the surviving points only.
double exact_diameter(const Eigen::Matrix3Xf& xyz);

}  // namespace detail
}  // namespace grasplab::learning
