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

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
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

// Open-addressing hash map from a 64-bit cell key to a 32-bit index.
class FlatIndexMap {
 public:
  static constexpr std::uint32_t kEmpty = 0xffffffffu;
  void reset(std::size_t expected) {
    std::size_t cap = 64;
    while (cap < 2 * expected) cap <<= 1;
    keys_.assign(cap, kNoKey);
    values_.assign(cap, kEmpty);
    mask_ = cap - 1;
    size_ = 0;
  }
  // the value slot of `key`, kEmpty when new (the caller fills it)
  std::uint32_t& find_or_insert(std::uint64_t key) {
    if (2 * (size_ + 1) > keys_.size()) grow();
    std::size_t i = hash(key) & mask_;
    while (keys_[i] != kNoKey && keys_[i] != key) i = (i + 1) & mask_;
    if (keys_[i] == kNoKey) {
      keys_[i] = key;
      ++size_;
    }
    return values_[i];
  }
  // kEmpty when absent
  std::uint32_t find(std::uint64_t key) const {
    std::size_t i = hash(key) & mask_;
    while (keys_[i] != kNoKey) {
      if (keys_[i] == key) return values_[i];
      i = (i + 1) & mask_;
    }
    return kEmpty;
  }

 private:
  static constexpr std::uint64_t kNoKey = ~0ull;
  static std::size_t hash(std::uint64_t k) {
    k ^= k >> 33;
    k *= 0xff51afd7ed558ccdull;
    k ^= k >> 33;
    return static_cast<std::size_t>(k);
  }
  void grow() {
    std::vector<std::uint64_t> keys = std::move(keys_);
    std::vector<std::uint32_t> values = std::move(values_);
    keys_.assign(keys.size() * 2, kNoKey);
    values_.assign(keys.size() * 2, kEmpty);
    mask_ = keys_.size() - 1;
    size_ = 0;
    for (std::size_t i = 0; i < keys.size(); ++i)
      if (keys[i] != kNoKey) find_or_insert(keys[i]) = values[i];
  }
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> values_;
  std::size_t mask_ = 0, size_ = 0;
};

// Euclidean clustering (the region growing of PCL's
// extractEuclideanClusters) with a uniform hash grid of cell size =
// tolerance as the neighbour search: neighbours lie in the 27 cells around.
std::vector<std::vector<int>> grid_euclidean_clusters(const std::vector<Eigen::Vector3f>& pts,
                                                      float tol, int min_size, int max_size) {
  std::vector<std::vector<int>> clusters;
  const std::size_t n = pts.size();
  if (n == 0) return clusters;
  auto cell_of = [tol](const Eigen::Vector3f& p) {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / tol)),
                           static_cast<int>(std::floor(p.y() / tol)),
                           static_cast<int>(std::floor(p.z() / tol)));
  };
  auto key_of = [](const Eigen::Vector3i& c) {
    return (static_cast<std::uint64_t>(c.x() + (1 << 20)) << 42) |
           (static_cast<std::uint64_t>(c.y() + (1 << 20)) << 21) |
           static_cast<std::uint64_t>(c.z() + (1 << 20));
  };
  // cells as linked lists of points
  thread_local FlatIndexMap heads;
  heads.reset(n);
  thread_local std::vector<std::uint32_t> next;
  thread_local std::vector<Eigen::Vector3i> cell;
  next.assign(n, FlatIndexMap::kEmpty);
  cell.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    cell[i] = cell_of(pts[i]);
    std::uint32_t& h = heads.find_or_insert(key_of(cell[i]));
    next[i] = h;
    h = static_cast<std::uint32_t>(i);
  }
  const float tol2 = tol * tol;
  thread_local std::vector<char> done;
  done.assign(n, 0);
  std::vector<int> members;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (done[seed]) continue;
    members.clear();
    members.push_back(static_cast<int>(seed));
    done[seed] = 1;
    for (std::size_t q = 0; q < members.size(); ++q) {
      const int p = members[q];
      const Eigen::Vector3i& c = cell[p];
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            for (std::uint32_t j = heads.find(key_of(c + Eigen::Vector3i(dx, dy, dz)));
                 j != FlatIndexMap::kEmpty; j = next[j]) {
              if (done[j] || (pts[j] - pts[p]).squaredNorm() > tol2) continue;
              done[j] = 1;
              members.push_back(static_cast<int>(j));
            }
          }
    }
    if (static_cast<int>(members.size()) >= min_size &&
        static_cast<int>(members.size()) <= max_size)
      clusters.push_back(members);
  }
  return clusters;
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
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
  };
  auto t0 = Clock::now();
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
  // one voxel per occupied cell: sums of position and colour, label votes
  struct Acc {
    double x = 0, y = 0, z = 0;
    std::uint32_t r = 0, g = 0, b = 0, n = 0;
    std::uint32_t first_vote = 0;  // index into votes (linked by next)
  };
  thread_local std::vector<Acc> accs;
  thread_local FlatIndexMap cells;
  struct Vote {
    std::uint16_t label;
    std::uint32_t count, next;
  };
  thread_local std::vector<Vote> votes;
  accs.clear();
  votes.clear();
  votes.push_back({0, 0, 0});  // index 0 = end of list
  cells.reset(scene.points.size() / 4 + 16);
  const float inv_leaf = 1.0f / leaf;
  // consecutive points of a depth image often share a voxel: remember the last one
  std::uint64_t last_key = ~0ull;
  std::uint32_t last_slot = 0;
  for (std::size_t i = 0; i < scene.points.size(); ++i) {
    const ColoredPoint& p = scene.points[i];
    if (p.x < x0 || p.x > x1 || p.y < y0 || p.y > y1 || p.z < z0 || p.z > z1) continue;
    ++st.cropped_points;
    const std::uint64_t ix = static_cast<std::uint64_t>((p.x - x0) * inv_leaf);
    const std::uint64_t iy = static_cast<std::uint64_t>((p.y - y0) * inv_leaf);
    const std::uint64_t iz = static_cast<std::uint64_t>((p.z - z0) * inv_leaf);
    const std::uint64_t key = ix + nx * (iy + ny * iz);
    if (key != last_key) {
      std::uint32_t& slot = cells.find_or_insert(key);
      if (slot == FlatIndexMap::kEmpty) {
        slot = static_cast<std::uint32_t>(accs.size());
        accs.emplace_back();
      }
      last_key = key;
      last_slot = slot;
    }
    Acc& a = accs[last_slot];
    a.x += p.x;
    a.y += p.y;
    a.z += p.z;
    a.r += p.r;
    a.g += p.g;
    a.b += p.b;
    ++a.n;
    const std::uint16_t l = point_labels.empty() ? 0 : point_labels[i];
    std::uint32_t v = a.first_vote;
    while (v != 0 && votes[v].label != l) v = votes[v].next;
    if (v != 0) {
      ++votes[v].count;
    } else {
      votes.push_back({l, 1, a.first_vote});
      a.first_vote = static_cast<std::uint32_t>(votes.size() - 1);
    }
  }
  thread_local std::vector<VoxelPoint> voxels;
  voxels.clear();
  voxels.reserve(accs.size());
  for (const Acc& a : accs) {
    const double m = a.n;
    std::uint16_t best = 0;
    std::uint32_t best_count = 0;
    for (std::uint32_t v = a.first_vote; v != 0; v = votes[v].next)
      if (votes[v].count > best_count) {
        best_count = votes[v].count;
        best = votes[v].label;
      }
    voxels.push_back({static_cast<float>(a.x / m), static_cast<float>(a.y / m),
                      static_cast<float>(a.z / m), static_cast<std::uint8_t>(a.r / m + 0.5),
                      static_cast<std::uint8_t>(a.g / m + 0.5),
                      static_cast<std::uint8_t>(a.b / m + 0.5), best});
  }
  st.voxel_points = voxels.size();
  st.voxel_ms = since(t0);
  auto t1 = Clock::now();
  if (voxels.size() < 3) return objects;

  // table plane: RANSAC with the normal near +z on at most kRansacPoints voxels
  constexpr std::size_t kRansacPoints = 8000;
  const std::size_t step = voxels.size() / kRansacPoints + 1;
  pcl::PointCloud<pcl::PointXYZ>::Ptr vcloud(new pcl::PointCloud<pcl::PointXYZ>);
  vcloud->points.reserve(voxels.size() / step + 1);
  for (std::size_t i = 0; i < voxels.size(); i += step)
    vcloud->points.emplace_back(voxels[i].x, voxels[i].y, voxels[i].z);
  vcloud->width = static_cast<std::uint32_t>(vcloud->points.size());
  vcloud->height = 1;
  vcloud->is_dense = true;

  pcl::SACSegmentation<pcl::PointXYZ> sac;
  sac.setOptimizeCoefficients(false);
  sac.setModelType(pcl::SACMODEL_PERPENDICULAR_PLANE);
  sac.setMethodType(pcl::SAC_RANSAC);
  sac.setAxis(Eigen::Vector3f::UnitZ());
  sac.setEpsAngle(params.plane_max_tilt_rad);
  sac.setDistanceThreshold(params.plane_threshold_m);
  sac.setMaxIterations(params.plane_max_iterations);
  sac.setInputCloud(vcloud);
  pcl::PointIndices sample_inliers;
  pcl::ModelCoefficients coeff;
  sac.segment(sample_inliers, coeff);
  if (sample_inliers.indices.size() < 3 || coeff.values.size() != 4) return objects;
  Eigen::Vector4f plane(coeff.values[0], coeff.values[1], coeff.values[2], coeff.values[3]);
  if (!(plane.head<3>().norm() > 0)) return objects;
  plane /= plane.head<3>().norm();
  if (plane.z() < 0) plane = -plane;

  // inliers among all voxels, then a least-squares refit on them (twice)
  std::vector<int> inlier_idx;
  for (int pass = 0; pass < 2; ++pass) {
    inlier_idx.clear();
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < voxels.size(); ++i) {
      const VoxelPoint& v = voxels[i];
      if (std::abs(plane.x() * v.x + plane.y() * v.y + plane.z() * v.z + plane.w()) <=
          params.plane_threshold_m) {
        inlier_idx.push_back(static_cast<int>(i));
        mean += Eigen::Vector3d(v.x, v.y, v.z);
      }
    }
    if (inlier_idx.size() < 3) return objects;
    mean /= static_cast<double>(inlier_idx.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int i : inlier_idx) {
      const Eigen::Vector3d d = Eigen::Vector3d(voxels[i].x, voxels[i].y, voxels[i].z) - mean;
      cov += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    Eigen::Vector3d normal = eig.eigenvectors().col(0);
    if (normal.z() < 0) normal = -normal;
    plane = Eigen::Vector4f(static_cast<float>(normal.x()), static_cast<float>(normal.y()),
                            static_cast<float>(normal.z()), static_cast<float>(-normal.dot(mean)));
  }
  if (std::acos(std::min(1.0f, plane.z())) > params.plane_max_tilt_rad + 1e-3) return objects;
  st.plane_found = true;
  for (int i = 0; i < 4; ++i) st.plane[i] = plane[i];
  st.plane_inliers = inlier_idx.size();

  // the table's extent: convex hull of its inliers seen from above
  // (hull candidates: the extreme inliers of each leaf-wide strip in x and in y)
  const std::size_t bins_x = static_cast<std::size_t>((x1 - x0) * inv_leaf) + 1;
  const std::size_t bins_y = static_cast<std::size_t>((y1 - y0) * inv_leaf) + 1;
  std::vector<int> min_y(bins_x, -1), max_y(bins_x, -1), min_x(bins_y, -1), max_x(bins_y, -1);
  for (int i : inlier_idx) {
    const VoxelPoint& v = voxels[i];
    const std::size_t bx =
        std::min(bins_x - 1, static_cast<std::size_t>(std::max(0.0f, (v.x - x0) * inv_leaf)));
    const std::size_t by =
        std::min(bins_y - 1, static_cast<std::size_t>(std::max(0.0f, (v.y - y0) * inv_leaf)));
    if (min_y[bx] < 0 || v.y < voxels[min_y[bx]].y) min_y[bx] = i;
    if (max_y[bx] < 0 || v.y > voxels[max_y[bx]].y) max_y[bx] = i;
    if (min_x[by] < 0 || v.x < voxels[min_x[by]].x) min_x[by] = i;
    if (max_x[by] < 0 || v.x > voxels[max_x[by]].x) max_x[by] = i;
  }
  std::vector<Eigen::Vector2f> in2;
  for (const auto* bins : {&min_y, &max_y, &min_x, &max_x})
    for (int i : *bins)
      if (i >= 0) in2.emplace_back(voxels[i].x, voxels[i].y);
  const std::vector<Eigen::Vector2f> hull = convex_hull_2d(std::move(in2));

  // objects: above the plane, over the table
  std::vector<Eigen::Vector3f> above;
  std::vector<std::uint32_t> above_index;
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const VoxelPoint& v = voxels[i];
    const float h = plane.x() * v.x + plane.y() * v.y + plane.z() * v.z + plane.w();
    if (h <= params.min_height_m || h > params.max_height_m) continue;
    if (!inside_convex(hull, Eigen::Vector2f(v.x, v.y))) continue;
    above.emplace_back(v.x, v.y, v.z);
    above_index.push_back(static_cast<std::uint32_t>(i));
  }
  st.above_plane_points = above.size();
  st.plane_ms = since(t1);
  auto t2 = Clock::now();
  if (above.empty()) return objects;

  std::vector<std::vector<int>> clusters;
  if (params.cluster_method == ClusterMethod::kHashGrid) {
    clusters = grid_euclidean_clusters(above, static_cast<float>(params.cluster_tolerance_m),
                                       params.min_cluster_points, params.max_cluster_points);
  } else {
    pcl::PointCloud<pcl::PointXYZ>::Ptr ac(new pcl::PointCloud<pcl::PointXYZ>);
    for (const auto& p : above) ac->points.emplace_back(p.x(), p.y(), p.z());
    ac->width = static_cast<std::uint32_t>(ac->points.size());
    ac->height = 1;
    ac->is_dense = true;
    pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>(false));
    tree->setInputCloud(ac);
    pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
    ec.setClusterTolerance(params.cluster_tolerance_m);
    ec.setMinClusterSize(params.min_cluster_points);
    ec.setMaxClusterSize(params.max_cluster_points);
    ec.setSearchMethod(tree);
    ec.setInputCloud(ac);
    std::vector<pcl::PointIndices> found;
    ec.extract(found);
    for (auto& c : found) clusters.push_back(std::move(c.indices));
  }

  std::vector<std::pair<std::uint16_t, int>> counts;
  for (const std::vector<int>& c : clusters) {
    SegmentedObject obj;
    obj.cloud.frame = kBaseFrame;
    obj.cloud.points.reserve(c.size());
    counts.clear();
    std::size_t labelled = 0;
    double cx = 0, cy = 0, cz = 0;
    for (int ai : c) {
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
    const double m = static_cast<double>(c.size());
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
  st.cluster_ms = since(t2);
  return objects;
}

}  // namespace grasplab::sim
