// What a scripted participant knows and does with its hands: the table's
// sections (the numbers printed in docs/protocol.md's scene description;
// the bot does not link the simulator), the objects it sees in the
// segmented clouds, grasp candidates planned from those clouds alone, and
// marker paths dragged in small smooth steps. Everything in base_link
// (x forward, y left, z up), metres and radians. Tool frame of a gripper:
// origin between the fingertips, x = approach, y = closing direction.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/live/binary_frames.hpp"

namespace grasplab::bots {

// The table top: x 0.30..0.90 (near edge to far), y -0.55..0.55 (right to
// left), top at z 0.70; 2 rows x 3 columns; section k = row * 3 + column,
// row 0 nearer the robot, column 0 on the robot's right.
inline constexpr double kTableXNear = 0.30, kTableXFar = 0.90;
inline constexpr double kTableYRight = -0.55, kTableYLeft = 0.55;
inline constexpr double kTableTopZ = 0.70;
inline constexpr int kTableRows = 2, kTableColumns = 3;
inline constexpr int kTableSections = kTableRows * kTableColumns;

struct SectionBounds {
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;
  Eigen::Vector2d centre() const { return {0.5 * (x_min + x_max), 0.5 * (y_min + y_max)}; }
};
// Section containing (x, y), -1 off the table.
int table_section_at(double x, double y);
// Bounds of section k (0..5); k outside gives the whole table.
SectionBounds table_section_bounds(int k);

// Poses from `from` (exclusive) to `to` (inclusive) for a dragged marker:
// consecutive poses at most step_m apart in position and step_rad in
// rotation, spaced by a minimum-jerk profile (slow at both ends, as a hand
// moves a mouse). At least one pose, at most max_steps (the spacing grows
// when the limit binds). step_m, step_rad > 0.
std::vector<Eigen::Isometry3d> marker_path(const Eigen::Isometry3d& from,
                                           const Eigen::Isometry3d& to, double step_m,
                                           double step_rad, int max_steps = 400);

// One segmented object cluster as the participant sees it.
struct SeenObject {
  std::size_t index = 0;  // position in the cloud frame
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d min = Eigen::Vector3d::Zero(), max = Eigen::Vector3d::Zero();
  PointCloud cloud;  // base_link
};
// Clusters with at least min_points points whose centroid is over the
// table, in frame order.
std::vector<SeenObject> seen_objects(const std::vector<live::FrameObject>& frame,
                                     std::size_t min_points = 40);

struct GraspCandidate {
  Eigen::Isometry3d grasp = Eigen::Isometry3d::Identity();  // tool frame at closing
  std::string arm;                                          // "left" | "right"
  double approach_distance = 0.10;  // m backed off along the tool's -x for the pre-grasp
  double width = 0;                 // m, object width between the fingers (planner)
  double score = 0;                 // planner score, lower for tilted variants
  double tilt = 0;                  // rad, approach tilted towards the robot
  std::string kind;                 // "top" | "side"
};
// Candidates for one object from the geometric baseline planner on its
// cloud, each top grasp also tilted towards the robot (0.3, 0.6 rad) for
// objects the arm cannot reach straight from above; the arm on the
// object's side of the robot. Best first. Errors: the planner's
// (invalid cloud) or not_found when no grasp fits the gripper.
Result<std::vector<GraspCandidate>> plan_candidates(const SeenObject& object);

// Applies a participant's aim error: position noise (sigma_xy
// horizontally, sigma_z vertically, m) and a rotation about the vertical
// (sigma_yaw, rad) around the grasp point. sigmas >= 0.
Eigen::Isometry3d perturb_grasp(const Eigen::Isometry3d& grasp, double sigma_xy, double sigma_z,
                                double sigma_yaw, std::mt19937_64& rng);

// The label a participant types for an object shown as `name`: the name
// itself, or with probability error_rate a mistake (another object's name
// or a typo). Always 1..64 printable characters.
std::string choose_label(const std::string& name, double error_rate, std::mt19937_64& rng,
                         bool* mistaken = nullptr);

}  // namespace grasplab::bots
