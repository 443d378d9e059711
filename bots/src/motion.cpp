#include "grasplab/bots/motion.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "grasplab/learning/baseline_planner.hpp"

namespace grasplab::bots {

int table_section_at(double x, double y) {
  if (!(x >= kTableXNear && x <= kTableXFar && y >= kTableYRight && y <= kTableYLeft)) return -1;
  const int row =
      std::min(kTableRows - 1,
               static_cast<int>((x - kTableXNear) / (kTableXFar - kTableXNear) * kTableRows));
  const int col =
      std::min(kTableColumns - 1,
               static_cast<int>((y - kTableYRight) / (kTableYLeft - kTableYRight) * kTableColumns));
  return row * kTableColumns + col;
}

SectionBounds table_section_bounds(int k) {
  if (k < 0 || k >= kTableSections) return {kTableXNear, kTableXFar, kTableYRight, kTableYLeft};
  const int row = k / kTableColumns, col = k % kTableColumns;
  const double dx = (kTableXFar - kTableXNear) / kTableRows;
  const double dy = (kTableYLeft - kTableYRight) / kTableColumns;
  return {kTableXNear + row * dx, kTableXNear + (row + 1) * dx, kTableYRight + col * dy,
          kTableYRight + (col + 1) * dy};
}

std::vector<Eigen::Isometry3d> marker_path(const Eigen::Isometry3d& from,
                                           const Eigen::Isometry3d& to, double step_m,
                                           double step_rad, int max_steps) {
  step_m = std::max(step_m, 1e-4);
  step_rad = std::max(step_rad, 1e-4);
  max_steps = std::max(max_steps, 1);
  const Eigen::Vector3d p0 = from.translation(), p1 = to.translation();
  const Eigen::Quaterniond q0(from.linear()), q1(to.linear());
  const double dist = (p1 - p0).norm();
  const double angle = q0.angularDistance(q1);
  // the minimum-jerk profile's steepest part moves 1.875x the mean speed:
  // size the step count so the largest step stays under the limits
  const double need = 1.875 * std::max(dist / step_m, angle / step_rad);
  const int n = std::clamp(static_cast<int>(std::ceil(need)), 1, max_steps);
  std::vector<Eigen::Isometry3d> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int i = 1; i <= n; ++i) {
    const double t = static_cast<double>(i) / n;
    const double s = t * t * t * (10 - 15 * t + 6 * t * t);  // minimum jerk, 0..1
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.translation() = p0 + s * (p1 - p0);
    p.linear() = q0.slerp(s, q1).normalized().toRotationMatrix();
    out.push_back(p);
  }
  out.back() = to;
  return out;
}

std::vector<SeenObject> seen_objects(const std::vector<live::FrameObject>& frame,
                                     std::size_t min_points) {
  std::vector<SeenObject> out;
  for (std::size_t i = 0; i < frame.size(); ++i) {
    const live::FrameObject& o = frame[i];
    if (o.points.size() < min_points) continue;
    SeenObject s;
    s.index = i;
    s.min = Eigen::Vector3d::Constant(1e9);
    s.max = Eigen::Vector3d::Constant(-1e9);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    bool finite = true;
    for (const ColoredPoint& p : o.points) {
      const Eigen::Vector3d v(p.x, p.y, p.z);
      if (!v.allFinite()) {
        finite = false;
        break;
      }
      sum += v;
      s.min = s.min.cwiseMin(v);
      s.max = s.max.cwiseMax(v);
    }
    if (!finite) continue;
    s.centroid = sum / static_cast<double>(o.points.size());
    if (table_section_at(s.centroid.x(), s.centroid.y()) < 0) continue;
    s.cloud.points = o.points;
    out.push_back(std::move(s));
  }
  return out;
}

Result<std::vector<GraspCandidate>> plan_candidates(const SeenObject& object) {
  Result<std::vector<learning::BaselineGrasp>> planned =
      learning::plan_geometric_grasps(object.cloud);
  if (!planned) return planned.error();
  if (planned->empty())
    return make_error("not_found", "no grasp of this object fits the gripper", "cloud");
  const std::string arm = object.centroid.y() >= 0 ? "left" : "right";
  std::vector<GraspCandidate> out;
  // axis to tilt about: horizontal, perpendicular to the robot->object line
  Eigen::Vector3d towards(object.centroid.x(), object.centroid.y(), 0);
  if (towards.norm() < 1e-6) towards = Eigen::Vector3d::UnitX();
  towards.normalize();
  const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ().cross(towards).normalized();
  for (const std::array<double, 2>& tilt_and_penalty :
       {std::array<double, 2>{0.0, 0.0}, {0.3, 0.05}, {0.6, 0.1}}) {
    for (const learning::BaselineGrasp& g : *planned) {
      if (tilt_and_penalty[0] > 0 && g.kind != "top") continue;
      GraspCandidate c;
      c.grasp = g.pose;
      if (tilt_and_penalty[0] > 0)
        c.grasp.linear() =
            Eigen::AngleAxisd(-tilt_and_penalty[0], axis).toRotationMatrix() * g.pose.linear();
      c.arm = arm;
      c.width = g.width;
      c.score = g.score - tilt_and_penalty[1];
      c.tilt = tilt_and_penalty[0];
      c.kind = g.kind;
      out.push_back(c);
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const GraspCandidate& a, const GraspCandidate& b) {
    return a.score > b.score;
  });
  return out;
}

Eigen::Isometry3d perturb_grasp(const Eigen::Isometry3d& grasp, double sigma_xy, double sigma_z,
                                double sigma_yaw, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Isometry3d out = grasp;
  out.translation() += Eigen::Vector3d(sigma_xy * n(rng), sigma_xy * n(rng), sigma_z * n(rng));
  out.linear() =
      Eigen::AngleAxisd(sigma_yaw * n(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
      grasp.linear();
  return out;
}

namespace {

// Names of everyday objects a participant might confuse (the lab's object
// set and a few more).
constexpr std::array<const char*, 16> kObjectNames = {
    "bowl", "cup",  "book",   "dragon", "duck", "phone",  "truck", "basket",
    "bone", "ball", "bottle", "hammer", "toy",  "flower", "mug",   "box"};

}  // namespace

std::string choose_label(const std::string& name, double error_rate, std::mt19937_64& rng,
                         bool* mistaken) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::string base = name;
  // printable, 1..64 characters
  std::string clean;
  for (char ch : base)
    if (static_cast<unsigned char>(ch) >= 0x20 && ch != 0x7f) clean.push_back(ch);
  if (clean.size() > 64) clean.resize(64);
  if (clean.find_first_not_of(' ') == std::string::npos) clean = "object";
  const bool wrong = u(rng) < error_rate;
  if (mistaken) *mistaken = wrong;
  if (!wrong) return clean;
  if (u(rng) < 0.7 || clean.size() < 3) {
    // another object's name
    std::uniform_int_distribution<std::size_t> pick(0, kObjectNames.size() - 1);
    for (int i = 0; i < 8; ++i) {
      std::string other = kObjectNames[pick(rng)];
      if (other != clean) return other;
    }
    return clean == "box" ? "cup" : "box";
  }
  // a typo: two neighbouring letters swapped
  std::uniform_int_distribution<std::size_t> at(0, clean.size() - 2);
  std::string typo = clean;
  for (int i = 0; i < 8 && typo == clean; ++i) {
    const std::size_t k = at(rng);
    std::swap(typo[k], typo[k + 1]);
  }
  if (typo == clean) typo += "s";
  return typo;
}

}  // namespace grasplab::bots
