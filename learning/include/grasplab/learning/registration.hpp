// Pairwise registration of coloured object point clouds (paper §5): the
// strategy pieces of PCL's pipeline (downsampling + outlier removal, normals,
// keypoints, shape+colour descriptors, RANSAC correspondence rejection,
// point-to-plane ICP) behind a value-returning API like Open3D's.
//
// Frames: every cloud is in metres in the frame it names (normally base_link,
// x forward, y left, z up). Registration of a target T onto a base B returns
// `target_to_base`: the rigid transform that maps T's coordinates into B's.
//
// Features of a cloud are computed once by prepare_cloud() and cached in the
// PreparedCloud value (cheap to copy, immutable, thread-safe to share), so a
// cloud can be registered against many others without recomputation.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::learning {

// Parameters of prepare_cloud(). Lengths in metres.
struct PrepareParams {
  double voxel_size = 0.006;        // voxel-grid leaf; (0.001, 0.1]
  int outlier_neighbours = 16;      // statistical outlier removal: k nearest
  double outlier_std_mul = 2.5;     // drop points whose mean k-NN distance > mean + mul * sd
  double normal_radius = 0.02;      // neighbourhood for normals
  double keypoint_spacing = 0.012;  // uniform keypoints: one per cell of this size
  // at most this many keypoints (0 = no bound): a larger cloud (a big
  // object's merged model) gets wider cells. Matching and RANSAC grow with
  // the square of the keypoint count.
  std::size_t max_keypoints = 500;
  double feature_radius = 0.035;  // FPFH + colour descriptor neighbourhood
  double colour_weight = 60.0;    // descriptor weight of colour (0..1 scaled RGB) vs FPFH (0..100)
  // the fine level of the final ICP: input points at this voxel (m), with
  // normals; 0 = none (the final ICP is skipped)
  double fine_voxel = 0.003;         // [0.0005, 0.05] or 0
  double fine_normal_radius = 0.01;  // m, normals of the fine level
  std::size_t min_points = 20;       // fewer points after filtering -> error "too_few_points"
  std::size_t max_points = kMaxCloudPoints;  // more input points -> error "too_large"
  // FPFH by PCL's estimator instead of ours (same definition and scale, ~4x
  // the cost): the previous path, kept for before/after benchmarks
  bool pcl_fpfh = false;
};

// Where prepare_cloud() spent its time (ms), for benchmarks.
struct PrepareTimes {
  double filter = 0;       // voxel grid + statistical outlier removal
  double normals = 0;      // kd-tree + PCA normals
  double descriptors = 0;  // keypoints + FPFH + colour descriptors
  double attributes = 0;   // bounds, colour stats, exact diameter, extents
};

// A cloud prepared for registration: filtered points, normals, keypoints,
// descriptors and pre-computable attributes. Immutable once made.
class PreparedCloud {
 public:
  struct Data;  // defined in learning/src/prepared_data.hpp
  PreparedCloud() = default;
  explicit PreparedCloud(std::shared_ptr<const Data> d) : d_(std::move(d)) {}

  bool valid() const { return d_ != nullptr; }
  std::size_t size() const;         // points after downsampling and filtering
  std::size_t source_size() const;  // points of the input cloud
  std::size_t keypoint_count() const;
  Eigen::AlignedBox3d bounds() const;  // axis-aligned, in the cloud's frame
  Eigen::Vector3d centroid() const;
  Eigen::Vector3d colour_mean() const;    // mean r, g, b in [0, 255]
  Eigen::Vector3d colour_std() const;     // standard deviation of r, g, b
  double intensity_mean() const;          // mean of r+g+b per point (paper eq. 4), [0, 765]
  double intensity_std() const;           // sd of r+g+b per point (paper eq. 5)
  double spread() const;                  // exact diameter (m) of the filtered cloud
  Eigen::Vector3d extent_sorted() const;  // principal extents (m), descending
  PrepareTimes times() const;
  // The filtered cloud (frame of the input), e.g. to store or merge.
  PointCloud to_cloud() const;
  const Data& data() const { return *d_; }

 private:
  std::shared_ptr<const Data> d_;
};

// Errors: "invalid_argument" (empty cloud, non-finite coordinate, bad
// parameter, field names the culprit), "too_large" (> max_points),
// "too_few_points" (fewer than min_points survive filtering).
Result<PreparedCloud> prepare_cloud(const PointCloud& cloud, const PrepareParams& params = {});

// Why a registration stopped.
enum class StopReason {
  kConverged,              // ICP update below tolerance
  kMaxIterations,          // ICP ran out of iterations (result still usable)
  kTooFewCorrespondences,  // too few descriptor matches or ICP pairs
  kNoConsensus,            // RANSAC found no hypothesis with enough inliers
};
std::string to_string(StopReason r);

// Search space of the global alignment.
enum class DofMode {
  kGravity4Dof,  // yaw about base_link z + translation: objects resting on the table
  kFull6Dof,     // any rotation: objects lying on another face
  kAuto,         // 4-DOF first, 6-DOF fallback when 4-DOF fitness is poor
};

struct RegistrationParams {
  DofMode mode = DofMode::kAuto;
  int ransac_iterations = 3000;           // hypotheses tried per search
  double ransac_inlier_distance = 0.012;  // m, correspondence inlier after transform
  double edge_similarity = 0.85;          // prerejection: ratio of sample edge lengths >= this
  int matches_per_keypoint = 3;           // k nearest base descriptors per target keypoint
  int icp_iterations = 30;
  double icp_max_distance = 0.012;  // m, ICP pair rejection distance
  double icp_tolerance = 1e-5;  // stop when the update's rotation (rad) + translation (m) < this
  // ICP in two stages: each refined hypothesis gets this many iterations,
  // only the best (shape+colour) continues to icp_iterations; 0 = every
  // hypothesis to the end (the previous path, ~2x the ICP cost)
  int icp_coarse_iterations = 6;
  // 4-DOF: the colour yaw sweep for rotationally symmetric objects (see
  // registration.cpp, yaw_sweep_by_colour); false = the previous path
  bool colour_yaw_sweep = true;
  double fitness_distance = 0.008;  // m, fitness = share of T points with a B point within this
  double fallback_fitness = 0.6;    // kAuto: run 6-DOF when 4-DOF fitness is below this
  // RGB distance (0..441.7) under which a point pair also agrees in colour:
  // hypotheses and refined results are ranked by the share of target points
  // near a base point of similar colour; 0 = rank by shape alone
  double colour_tolerance = 30.0;
  // Turns that shape cannot tell apart: the result turned by 180 degrees
  // about the vertical through its centre (and, in 6-DOF, about the target's
  // two horizontal principal axes) is refined and kept when it explains
  // more target points in shape and colour (a truck end for end, a book's
  // spine against its page ends); false = the previous path
  bool test_half_turns = true;
  // The final precise ICP on the fine level of both clouds (point-to-plane,
  // pairs within fine_icp_max_distance, then half of it): iterations per
  // pass, 0 = off. An intensity-gradient term (coloured ICP) was tried and
  // dropped: shading differs between views of a turned object, and it
  // pulled the median error from 0.45 to 1.25 mm (bench_pair_pose).
  int fine_icp_iterations = 6;
  double fine_icp_max_distance = 0.005;
  // ICP cost bound: an iteration pairs at most this many target points, an
  // even stride through the level (0 = every point, the previous path).
  // A large object's merged model has thousands; a few hundred evenly
  // spread hold a rigid transform just as well.
  int icp_max_points = 600;
  int fine_icp_max_points = 2000;
  std::uint64_t seed = 1;  // RANSAC sampling seed (results are deterministic)
};

struct RegistrationResult {
  Eigen::Isometry3d target_to_base = Eigen::Isometry3d::Identity();
  double fitness = 0;  // [0, 1]: share of target points with a base point within fitness_distance
  double inlier_rmse = 0;  // m, RMS distance of those inlier pairs
  int iterations = 0;      // ICP iterations run
  int ransac_inliers = 0;  // correspondences consistent with the RANSAC hypothesis
  bool used_6dof = false;  // true when the 6-DOF search produced the result
  StopReason reason = StopReason::kNoConsensus;
  bool ok = false;  // a transform was found (converged or max_iterations)
  // Stage timings in milliseconds (for benchmarks).
  double ms_matching = 0, ms_ransac = 0, ms_icp = 0;
};

// Registers target onto base. Errors only for invalid inputs (unprepared
// cloud, bad parameter); a failed search is a result with ok == false.
Result<RegistrationResult> register_clouds(const PreparedCloud& base, const PreparedCloud& target,
                                           const RegistrationParams& params = {});

// Refines an initial guess with ICP only (no global search).
Result<RegistrationResult> refine_icp(const PreparedCloud& base, const PreparedCloud& target,
                                      const Eigen::Isometry3d& initial,
                                      const RegistrationParams& params = {});

// Transforms every point of a cloud (frame name kept unless given).
PointCloud transform_cloud(const PointCloud& cloud, const Eigen::Isometry3d& t);

// Concatenates base and target transformed into base's frame, then voxel
// downsamples at `voxel` (m) so merged models stay bounded.
PointCloud merge_clouds(const PointCloud& base, const PointCloud& target,
                        const Eigen::Isometry3d& target_to_base, double voxel);

// Checks a raw cloud before use: non-empty, finite, at most max_points.
Status validate_cloud(const PointCloud& cloud, std::size_t max_points = kMaxCloudPoints,
                      const std::string& field = "cloud");

}  // namespace grasplab::learning
