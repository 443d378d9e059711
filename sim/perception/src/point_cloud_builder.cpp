#include "grasplab/sim/point_cloud_builder.hpp"

#include <cmath>

namespace grasplab::sim {

PointCloud depth_to_cloud(const RenderedView& view, const CameraIntrinsics& k,
                          const Eigen::Isometry3d& base_from_camera, int stride,
                          std::vector<std::uint16_t>* point_labels) {
  PointCloud cloud;
  cloud.frame = grasplab::kBaseFrame;
  if (point_labels) point_labels->clear();
  const std::size_t n = static_cast<std::size_t>(std::max(view.width, 0)) *
                        static_cast<std::size_t>(std::max(view.height, 0));
  if (n == 0 || view.width != k.width || view.height != k.height || view.depth_m.size() != n ||
      view.rgb.size() != 3 * n || !base_from_camera.matrix().allFinite())
    return cloud;
  const bool have_labels = view.labels.size() == n;
  if (stride < 1) stride = 1;

  const Eigen::Matrix3f r = base_from_camera.linear().cast<float>();
  const Eigen::Vector3f t = base_from_camera.translation().cast<float>();
  const float inv_fx = static_cast<float>(1.0 / k.fx), inv_fy = static_cast<float>(1.0 / k.fy);
  const float cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);

  cloud.points.reserve(n / (static_cast<std::size_t>(stride) * stride) + 1);
  if (point_labels) point_labels->reserve(cloud.points.capacity());
  for (int v = 0; v < view.height; v += stride) {
    const float yn = (static_cast<float>(v) - cy) * inv_fy;
    for (int u = 0; u < view.width; u += stride) {
      const std::size_t i = static_cast<std::size_t>(v) * view.width + u;
      const float z = view.depth_m[i];
      if (!(z > 0) || !std::isfinite(z)) continue;
      const Eigen::Vector3f pc((static_cast<float>(u) - cx) * inv_fx * z, yn * z, z);
      const Eigen::Vector3f pb = r * pc + t;
      ColoredPoint p;
      p.x = pb.x();
      p.y = pb.y();
      p.z = pb.z();
      p.r = view.rgb[3 * i];
      p.g = view.rgb[3 * i + 1];
      p.b = view.rgb[3 * i + 2];
      cloud.points.push_back(p);
      if (point_labels) point_labels->push_back(have_labels ? view.labels[i] : 0);
    }
  }
  return cloud;
}

}  // namespace grasplab::sim
