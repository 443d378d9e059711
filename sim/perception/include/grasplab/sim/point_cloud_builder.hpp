// Depth image -> coloured point cloud in the robot base frame.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/point_cloud.hpp"
#include "grasplab/sim/camera.hpp"
#include "grasplab/sim/renderer.hpp"

namespace grasplab::sim {

// Back-projects every stride-th pixel (in both directions; stride >= 1,
// smaller values are treated as 1) with a valid depth (finite, > 0) into
// base_link using `base_from_camera` (the optical frame pose in base_link).
// Colours come from view.rgb. When point_labels is non-null it receives one
// label per output point from view.labels (0 when the view has no labels).
// The cloud's frame is "base_link". A view whose buffers do not match its
// size or the intrinsics gives an empty cloud.
PointCloud depth_to_cloud(const RenderedView& view, const CameraIntrinsics& k,
                          const Eigen::Isometry3d& base_from_camera, int stride,
                          std::vector<std::uint16_t>* point_labels);

}  // namespace grasplab::sim
