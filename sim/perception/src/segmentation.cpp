// Table-top segmentation. The only translation unit of sim/ that includes PCL.
#include "grasplab/sim/segmentation.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace grasplab::sim {
namespace {

struct VoxelPoint {
  float x, y, z;
  std::uint8_t r, g, b;
  std::uint16_t label;
};

Status check_range(double v, double lo, double hi, const char* name) {
  if (!std::isfinite(v) || v < lo || v > hi)
    return make_error("invalid_argument",
                      std::string(name) + " = " + std::to_string(v) + " outside " +
                          std::to_string(lo) + ".." + std::to_string(hi),
                      std::string("params.") + name);
  return ok_status();
}

Status check_params(const SegmentationParams& p) {
  for (auto s : {check_range(p.voxel_leaf_m, 0.001, 0.1, "voxel_leaf_m"),
                 check_range(p.plane_threshold_m, 0.001, 0.1, "plane_threshold_m"),
                 check_range(p.plane_max_tilt_rad, 0.0, 1.5, "plane_max_tilt_rad"),
                 check_range(p.plane_max_iterations, 1, 10000, "plane_max_iterations"),
                 check_range(p.min_height_m, 0.0, 1.0, "min_height_m"),
                 check_range(p.max_height_m, 0.0, 5.0, "max_height_m"),
                 check_range(p.cluster_tolerance_m, 0.001, 0.2, "cluster_tolerance_m"),
                 check_range(p.min_cluster_points, 1, 1e7, "min_cluster_points"),
                 check_range(p.max_cluster_points, 1, 1e7, "max_cluster_points")}) {
    if (!s) return s;
  }
  if (p.max_height_m <= p.min_height_m)
    return make_error("invalid_argument", "max_height_m must exceed min_height_m",
                      "params.max_height_m");
  if (p.max_cluster_points < p.min_cluster_points)
    return make_error("invalid_argument", "max_cluster_points below min_cluster_points",
                      "params.max_cluster_points");
  if (!is_finite(p.crop_min) || !is_finite(p.crop_max) || p.crop_min.x > p.crop_max.x ||
      p.crop_min.y > p.crop_max.y || p.crop_min.z > p.crop_max.z)
    return make_error("invalid_argument", "crop box must be finite with min <= max per axis",
                      "params.crop_min");
  const double span = std::max(
      {p.crop_max.x - p.crop_min.x, p.crop_max.y - p.crop_min.y, p.crop_max.z - p.crop_min.z});
  if (span / p.voxel_leaf_m > 1.0e6)
    return make_error("invalid_argument",
                      "crop box too large for the voxel leaf (> 1e6 voxels a side)",
                      "params.crop_max");
  return ok_status();
}

// 2-D convex hull (Andrew's monotone chain), counter-clockwise.
std::vector<Eigen::Vector2f> convex_hull_2d(std::vector<Eigen::Vector2f> pts) {
  if (pts.size() < 3) return pts;
  std::sort(pts.begin(), pts.end(), [](const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  auto cross = [](const Eigen::Vector2f& o, const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  std::vector<Eigen::Vector2f> h(2 * pts.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (std::size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(h[k - 2], h[k - 1], pts[i - 1]) <= 0) --k;
    h[k++] = pts[i - 1];
  }
  h.resize(k - 1);
  return h;
}

bool inside_convex(const std::vector<Eigen::Vector2f>& hull, const Eigen::Vector2f& p) {
  if (hull.size() < 3) return false;
  for (std::size_t i = 0; i < hull.size(); ++i) {
    const Eigen::Vector2f& a = hull[i];
    const Eigen::Vector2f& b = hull[(i + 1) % hull.size()];
    if ((b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x()) < 0) return false;
  }
  return true;
}

}  // namespace

Result<std::vector<SegmentedObject>> segment_tabletop(
    const PointCloud& scene, const std::vector<std::uint16_t>& point_labels,
    const SegmentationParams& params, SegmentationStats* stats) {
  SegmentationStats local;
  SegmentationStats& st = stats ? *stats : local;
  st = SegmentationStats{};
  if (Status s = check_params(params); !s) return s.error();
  if (scene.points.size() > kMaxCloudPoints)
    return make_error("invalid_argument",
                      "scene has " + std::to_string(scene.points.size()) + " points, more than " +
                          std::to_string(kMaxCloudPoints),
                      "scene.points");
  if (!point_labels.empty() && point_labels.size() != scene.points.size())
    return make_error("invalid_argument",
                      "point_labels has " + std::to_string(point_labels.size()) + " entries for " +
                          std::to_string(scene.points.size()) + " points",
                      "point_labels");
  for (std::size_t i = 0; i < scene.points.size(); ++i) {
    const ColoredPoint& p = scene.points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return make_error("invalid_argument", "point " + std::to_string(i) + " is NaN or infinite",
                        "scene.points[" + std::to_string(i) + "]");
  }
  st.input_points = scene.points.size();
  std::vector<SegmentedObject> objects;
  if (scene.points.empty()) return objects;

  // crop to the workspace and bin into voxels
  const float leaf = static_cast<float>(params.voxel_leaf_m);
  const float x0 = static_cast<float>(params.crop_min.x),
              y0 = static_cast<float>(params.crop_min.y),
              z0 = static_cast<float>(params.crop_min.z);
  const float x1 = static_cast<float>(params.crop_max.x),
              y1 = static_cast<float>(params.crop_max.y),
              z1 = static_cast<float>(params.crop_max.z);
  const std::uint64_t nx = static_cast<std::uint64_t>((x1 - x0) / leaf) + 1;
  const std::uint64_t ny = static_cast<std::uint64_t>((y1 - y0) / leaf) + 1;
  thread_local std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed;
  keyed.clear();
  keyed.reserve(scene.points.size());
  for (std::size_t i = 0; i < scene.points.size(); ++i) {
    const ColoredPoint& p = scene.points[i];
    if (p.x < x0 || p.x > x1 || p.y < y0 || p.y > y1 || p.z < z0 || p.z > z1) continue;
    const std::uint64_t ix = static_cast<std::uint64_t>((p.x - x0) / leaf);
    const std::uint64_t iy = static_cast<std::uint64_t>((p.y - y0) / leaf);
    const std::uint64_t iz = static_cast<std::uint64_t>((p.z - z0) / leaf);
    keyed.emplace_back(ix + nx * (iy + ny * iz), static_cast<std::uint32_t>(i));
  }
  st.cropped_points = keyed.size();
  std::sort(keyed.begin(), keyed.end());

  // one point per voxel: mean position and colour, majority label
  std::vector<VoxelPoint> voxels;
  voxels.reserve(keyed.size() / 2 + 1);
  std::vector<std::pair<std::uint16_t, int>> counts;
  for (std::size_t a = 0; a < keyed.size();) {
    std::size_t b = a;
    double sx = 0, sy = 0, sz = 0, sr = 0, sg = 0, sb = 0;
    counts.clear();
    while (b < keyed.size() && keyed[b].first == keyed[a].first) {
      const std::uint32_t i = keyed[b].second;
      const ColoredPoint& p = scene.points[i];
      sx += p.x;
      sy += p.y;
      sz += p.z;
      sr += p.r;
      sg += p.g;
      sb += p.b;
      const std::uint16_t l = point_labels.empty() ? 0 : point_labels[i];
      auto it = std::find_if(counts.begin(), counts.end(), [l](auto& c) { return c.first == l; });
      if (it == counts.end())
        counts.emplace_back(l, 1);
      else
        ++it->second;
      ++b;
    }
    const double m = static_cast<double>(b - a);
    const auto best = std::max_element(counts.begin(), counts.end(),
                                       [](auto& u, auto& v) { return u.second < v.second; });
    voxels.push_back({static_cast<float>(sx / m), static_cast<float>(sy / m),
                      static_cast<float>(sz / m), static_cast<std::uint8_t>(sr / m + 0.5),
                      static_cast<std::uint8_t>(sg / m + 0.5),
                      static_cast<std::uint8_t>(sb / m + 0.5), best->first});
    a = b;
  }
  st.voxel_points = voxels.size();
  if (voxels.size() < 3) return objects;

  // table plane: RANSAC with the normal near +z
  pcl::PointCloud<pcl::PointXYZ>::Ptr vcloud(new pcl::PointCloud<pcl::PointXYZ>);
  vcloud->points.resize(voxels.size());
  for (std::size_t i = 0; i < voxels.size(); ++i)
    vcloud->points[i] = pcl::PointXYZ(voxels[i].x, voxels[i].y, voxels[i].z);
  vcloud->width = static_cast<std::uint32_t>(voxels.size());
  vcloud->height = 1;
  vcloud->is_dense = true;

  pcl::SACSegmentation<pcl::PointXYZ> sac;
  sac.setOptimizeCoefficients(true);
  sac.setModelType(pcl::SACMODEL_PERPENDICULAR_PLANE);
  sac.setMethodType(pcl::SAC_RANSAC);
  sac.setAxis(Eigen::Vector3f::UnitZ());
  sac.setEpsAngle(params.plane_max_tilt_rad);
  sac.setDistanceThreshold(params.plane_threshold_m);
  sac.setMaxIterations(params.plane_max_iterations);
  sac.setInputCloud(vcloud);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coeff;
  sac.segment(inliers, coeff);
  if (inliers.indices.size() < 3 || coeff.values.size() != 4) return objects;
  Eigen::Vector4f plane(coeff.values[0], coeff.values[1], coeff.values[2], coeff.values[3]);
  const float nn = plane.head<3>().norm();
  if (!(nn > 0)) return objects;
  plane /= nn;
  if (plane.z() < 0) plane = -plane;
  if (std::acos(std::min(1.0f, plane.z())) > params.plane_max_tilt_rad + 1e-3) return objects;
  st.plane_found = true;
  for (int i = 0; i < 4; ++i) st.plane[i] = plane[i];
  st.plane_inliers = inliers.indices.size();

  // the table's extent: convex hull of its inliers seen from above
  std::vector<Eigen::Vector2f> in2;
  in2.reserve(inliers.indices.size());
  for (int i : inliers.indices) in2.emplace_back(voxels[i].x, voxels[i].y);
  const std::vector<Eigen::Vector2f> hull = convex_hull_2d(std::move(in2));

  // objects: above the plane, over the table
  pcl::PointCloud<pcl::PointXYZ>::Ptr above(new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<std::uint32_t> above_index;
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const VoxelPoint& v = voxels[i];
    const float h = plane.x() * v.x + plane.y() * v.y + plane.z() * v.z + plane.w();
    if (h <= params.min_height_m || h > params.max_height_m) continue;
    if (!inside_convex(hull, Eigen::Vector2f(v.x, v.y))) continue;
    above->points.emplace_back(v.x, v.y, v.z);
    above_index.push_back(static_cast<std::uint32_t>(i));
  }
  above->width = static_cast<std::uint32_t>(above->points.size());
  above->height = 1;
  above->is_dense = true;
  st.above_plane_points = above->points.size();
  if (above->points.empty()) return objects;

  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  tree->setInputCloud(above);
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(params.cluster_tolerance_m);
  ec.setMinClusterSize(params.min_cluster_points);
  ec.setMaxClusterSize(params.max_cluster_points);
  ec.setSearchMethod(tree);
  ec.setInputCloud(above);
  std::vector<pcl::PointIndices> clusters;
  ec.extract(clusters);

  for (const pcl::PointIndices& c : clusters) {
    SegmentedObject obj;
    obj.cloud.frame = kBaseFrame;
    obj.cloud.points.reserve(c.indices.size());
    counts.clear();
    std::size_t labelled = 0;
    double cx = 0, cy = 0, cz = 0;
    for (int ai : c.indices) {
      const VoxelPoint& v = voxels[above_index[ai]];
      obj.cloud.points.push_back({v.x, v.y, v.z, v.r, v.g, v.b});
      cx += v.x;
      cy += v.y;
      cz += v.z;
      if (v.label != 0) {
        ++labelled;
        auto it =
            std::find_if(counts.begin(), counts.end(), [&](auto& e) { return e.first == v.label; });
        if (it == counts.end())
          counts.emplace_back(v.label, 1);
        else
          ++it->second;
      }
    }
    const double m = static_cast<double>(c.indices.size());
    obj.centroid = {cx / m, cy / m, cz / m};
    obj.bounds = cloud_bounds(obj.cloud);
    if (labelled > 0) {
      const auto best = std::max_element(counts.begin(), counts.end(),
                                         [](auto& u, auto& v) { return u.second < v.second; });
      obj.truth_label = best->first;
      obj.truth_fraction = best->second / m;
    }
    objects.push_back(std::move(obj));
  }
  std::sort(objects.begin(), objects.end(), [](const SegmentedObject& a, const SegmentedObject& b) {
    return a.cloud.size() > b.cloud.size();
  });
  return objects;
}

}  // namespace grasplab::sim
