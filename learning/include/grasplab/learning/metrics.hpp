// The seven merge metrics of the paper (eq. 1-7) for a candidate merge of a
// target cloud T registered onto a base cloud B (R = T in B's frame).
//
//   overlap       eq.1  share of B points whose nearest R point is within delta, [0, 1]
//   distance_error eq.2 MEAN distance (m) from each B point to its nearest R point
//   colour_error  eq.3  mean RGB distance (0..441.7) between B points and their nearest
//                       R point, over overlapping points only; 441.7 (the maximum) when
//                       no point overlaps
//   colour_avg_diff eq.4 |mean(r+g+b) over B - mean(r+g+b) over T|, 0..765
//   colour_dev_diff eq.5 |sd(r+g+b) over B - sd(r+g+b) over T|
//   size_diff     eq.6  | |B| - |T| | (points)
//   spread_diff   eq.7  |diameter(B) - diameter(T)| (m); diameters are exact (see
//                       exact_diameter in docs/learning.md), not an O(n^2) loop
//
// delta defaults to 5 mm (the voxel size of prepared clouds is 6 mm; 5 mm
// separates "on the same surface" from "beside it" for noise-free views).
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/learning/registration.hpp"

namespace grasplab::learning {

inline constexpr double kDefaultDelta = 0.005;                   // m
inline constexpr double kMaxColourDistance = 441.6729559300637;  // sqrt(3) * 255

struct MergeMetrics {
  double overlap = 0;
  double distance_error = 0;
  double colour_error = 0;
  double colour_avg_diff = 0;
  double colour_dev_diff = 0;
  double size_diff = 0;
  double spread_diff = 0;

  static constexpr std::size_t kCount = 7;
  // Order: overlap, distance_error, colour_error, colour_avg_diff,
  // colour_dev_diff, size_diff, spread_diff (the attribute order of the tree).
  std::array<double, kCount> to_vector() const {
    return {overlap,         distance_error, colour_error, colour_avg_diff,
            colour_dev_diff, size_diff,      spread_diff};
  }
  static MergeMetrics from_vector(const std::array<double, kCount>& v);
  static const std::array<const char*, kCount>& names();
};

// Metrics on raw clouds: `registered` is T already transformed into B's
// frame (same points as `target`, same order). Any cloud size >= 1.
// Errors: empty or non-finite clouds, registered.size() != target.size(),
// delta not in (0, 1].
Result<MergeMetrics> compute_merge_metrics(const PointCloud& base, const PointCloud& target,
                                           const PointCloud& registered,
                                           double delta = kDefaultDelta);

// Metrics on prepared clouds with a registration transform (T -> B); uses
// the cached kd-trees, colour statistics and diameters.
MergeMetrics compute_merge_metrics(const PreparedCloud& base, const PreparedCloud& target,
                                   const Eigen::Isometry3d& target_to_base,
                                   double delta = kDefaultDelta);

// Largest pairwise distance between points of the cloud (m); exact.
double cloud_diameter(const PointCloud& cloud);

}  // namespace grasplab::learning
