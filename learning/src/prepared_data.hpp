// Internal: what a PreparedCloud caches, and shared cloud helpers.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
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
  // The vertical axis the surface turns about (x, y in the cloud's frame),
  // where the lines along the horizontal normals meet in the least-squares
  // sense: a round object's axis (a mug's body, a bowl, a ball's centre),
  // which partial views' centroids miss by up to a radius. Unset when the
  // normals do not fix a point (a single flat face).
  std::optional<Eigen::Vector2d> vertical_axis;
  // The fine level for the last, precise ICP (PrepareParams::fine_voxel;
  // empty when 0): the input at the fine voxel, without the points the
  // coarse level's outlier filter dropped, with normals.
  Eigen::Matrix3Xf fine_xyz, fine_normals;
  detail::KdIndex fine_index;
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

// Lowest z (m, in the frame x maps into) of the points `xyz` moved by x.
double lowest_moved_z(const Eigen::Matrix3Xf& xyz, const Eigen::Isometry3d& x);

}  // namespace detail
}  // namespace grasplab::learning
