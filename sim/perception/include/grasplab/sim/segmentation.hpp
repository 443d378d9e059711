// Table-top segmentation as a real robot does it, on a scene cloud in
// base_link: crop to the workspace -> voxel grid -> RANSAC plane with its
// normal near +z (the table) -> points above the plane and inside its
// extent -> Euclidean clusters. Ground-truth labels ride along for
// evaluation only; they never influence the clustering.
#pragma once

#include <cstdint>
#include <vector>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::sim {

// Neighbour search of the Euclidean clustering. Both give the same clusters
// (region growing with the same tolerance); the hash grid is ~10x faster on
// table-top scenes.
enum class ClusterMethod {
  kHashGrid,   // uniform grid of cell size = tolerance (default)
  kPclKdTree,  // pcl::EuclideanClusterExtraction with a FLANN kd-tree
};

struct SegmentationParams {
  // Workspace crop box in base_link, metres (min <= max per axis).
  Vec3 crop_min{0.2, -1.0, 0.3};
  Vec3 crop_max{1.6, 1.0, 1.6};
  double voxel_leaf_m = 0.005;         // 0.001 .. 0.1
  double plane_threshold_m = 0.01;     // RANSAC inlier distance, 0.001 .. 0.1
  double plane_max_tilt_rad = 0.17;    // plane normal within this of +z
  int plane_max_iterations = 200;      // 1 .. 10000
  double min_height_m = 0.008;         // above the plane; below = table (a phone is 1.2 cm thick)
  double max_height_m = 0.5;           // above the plane; above = ignored
  double cluster_tolerance_m = 0.015;  // Euclidean clustering distance, 0.001 .. 0.2
  int min_cluster_points = 30;         // after voxelisation
  int max_cluster_points = 50000;
  ClusterMethod cluster_method = ClusterMethod::kHashGrid;
};

struct SegmentedObject {
  PointCloud cloud;           // voxelised points, base_link
  int truth_label = -1;       // majority ground-truth label, -1 if no labelled points
  double truth_fraction = 0;  // share of the cluster's points carrying truth_label, 0..1
  Vec3 centroid;              // base_link, metres
  CloudBounds bounds;         // base_link, metres
};

// Extra output of a segmentation run, for tests and benchmarks.
struct SegmentationStats {
  std::size_t input_points = 0;
  std::size_t cropped_points = 0;
  std::size_t voxel_points = 0;
  std::size_t plane_inliers = 0;
  std::size_t above_plane_points = 0;
  double plane[4] = {0, 0, 1, 0};  // a x + b y + c z + d = 0, unit normal pointing up
  bool plane_found = false;
  // wall-clock milliseconds per stage
  double voxel_ms = 0;    // crop + voxel grid
  double plane_ms = 0;    // RANSAC + table extent + points above
  double cluster_ms = 0;  // Euclidean clustering + output
};

// Segments `scene` (base_link). point_labels is either empty or one label
// per scene point (0 = background / unknown). Clusters are sorted by
// decreasing size.
// Returns an empty list for an empty scene or when no table plane is found.
// Errors: "invalid_argument" — a NaN/inf point (field "scene.points[i]"),
// point_labels of the wrong size (field "point_labels"), parameters out of
// range (field "params.<name>"), more than kMaxCloudPoints points.
Result<std::vector<SegmentedObject>> segment_tabletop(
    const PointCloud& scene, const std::vector<std::uint16_t>& point_labels,
    const SegmentationParams& params, SegmentationStats* stats = nullptr);

}  // namespace grasplab::sim
