#include "grasplab/sim/environment.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include <nlohmann/json.hpp>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/jpeg.hpp"
#include "grasplab/sim/mesh_builder.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/sim/point_cloud_builder.hpp"
#include "grasplab/sim/resting_poses.hpp"
#include "physics_world.hpp"

namespace grasplab::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kLiftHeight = 0.05;           // m: pickup success threshold above the table
constexpr double kRestLinear = 0.01;           // m/s: below this an object counts as still
constexpr double kRestAngular = 0.05;          // rad/s
constexpr double kRestSeconds = 0.5;           // s still before "at rest"
constexpr double kSettleSeconds = 0.15;        // s the fingers must be still to finish a motion
constexpr std::uint16_t kRobotLabel = 0xffff;  // label of robot pixels (self-filtered)
constexpr int kStateVersion = 1;
// m between object footprints when placed: more than the segmentation's
// cluster distance, so neighbours never merge into one cluster
constexpr double kPlacementGap = 0.045;
constexpr double kDefaultHeadTilt = 1.05;  // rad: the head looks down at the table

using Iso = Eigen::Isometry3d;

Iso translation(double x, double y, double z) {
  Iso t = Iso::Identity();
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

// Per-arm event detection state (paper: pickups, failures, placements).
struct ArmEvents {
  bool closed = false;      // last command
  bool motion_done = true;  // the last open/close finished
  double still_since = 0;   // s, fingers not moving since
  double last_opening = 0.09;
  double close_tool_z = 0;           // tool height when the close finished
  Iso close_tool = Iso::Identity();  // tool frame (base_link) when the close finished
  bool attempt_open = false;         // a close happened and has not been judged
  int held = -1;                     // object index held by both fingers
  int picked = -1;                   // object picked up (success reported)
  double lost_contact_since = -1;
  bool beyond_table = false;
};

struct ArmState {
  ArmJoints q{};
  Iso tool = Iso::Identity();  // current tool frame
  Iso goal = Iso::Identity();  // reachable goal the tool moves to
  ArmJoints q_goal{};          // joints that put the tool at goal
  bool joint_mode = false;     // following q_goal in joint space
  bool moving = false;
  ArmEvents ev;
};

// Axis-aligned finger + palm box corners in the tool frame (for table clearance).
std::vector<Eigen::Vector3d> gripper_corners(const GripperGeometry& g, double opening) {
  std::vector<Eigen::Vector3d> c;
  const double x0 = g.palm_front_x, x1 = g.palm_front_x + g.finger_length;
  for (int side : {1, -1})
    for (double x : {x0, x1})
      for (double y : {opening / 2, opening / 2 + g.finger_thickness})
        for (double z : {-g.finger_height / 2, g.finger_height / 2}) c.emplace_back(x, side * y, z);
  for (double x : {x0 - 0.08, x0})
    for (double y : {-0.045, 0.045})
      for (double z : {-0.025, 0.025}) c.emplace_back(x, y, z);
  return c;
}

nlohmann::json pose_json(const Iso& t) {
  const Eigen::Quaterniond q(t.linear());
  return {{"p", {t.translation().x(), t.translation().y(), t.translation().z()}},
          {"q", {q.w(), q.x(), q.y(), q.z()}}};
}

Result<Iso> pose_from_json(const nlohmann::json& j, const std::string& field) {
  if (!j.is_object() || !j.contains("p") || !j.contains("q") || !j["p"].is_array() ||
      !j["q"].is_array() || j["p"].size() != 3 || j["q"].size() != 4)
    return make_error("invalid_argument", "pose needs p[3] and q[4]", field);
  double v[7];
  for (int i = 0; i < 7; ++i) {
    const nlohmann::json& e = i < 3 ? j["p"][i] : j["q"][i - 3];
    if (!e.is_number()) return make_error("invalid_argument", "pose values must be numbers", field);
    v[i] = e.get<double>();
    if (!std::isfinite(v[i]))
      return make_error("invalid_argument", "pose values must be finite", field);
  }
  Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  if (q.norm() < 1e-6) return make_error("invalid_argument", "zero quaternion", field);
  Iso t = Iso::Identity();
  t.linear() = q.normalized().toRotationMatrix();
  t.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return t;
}

}  // namespace

std::string_view to_string(SimEventType t) {
  switch (t) {
    case SimEventType::kGripperClosed:
      return "gripper_closed";
    case SimEventType::kGripperOpened:
      return "gripper_opened";
    case SimEventType::kPickupSucceeded:
      return "pickup_succeeded";
    case SimEventType::kPickupFailed:
      return "pickup_failed";
    case SimEventType::kObjectReleased:
      return "object_released";
    case SimEventType::kObjectAtRest:
      return "object_at_rest";
    case SimEventType::kHeldBeyondTable:
      return "held_beyond_table";
    case SimEventType::kHeldOverTable:
      return "held_over_table";
    case SimEventType::kObjectBroken:
      return "object_broken";
    case SimEventType::kPartDetached:
      return "part_detached";
    case SimEventType::kSimulationReset:
      return "simulation_reset";
  }
  return "unknown";
}

std::string_view to_string(CameraId c) {
  switch (c) {
    case CameraId::kHead:
      return "head";
    case CameraId::kLeftForearm:
      return "left_forearm";
    case CameraId::kRightForearm:
      return "right_forearm";
  }
  return "head";
}

Result<CameraId> camera_from_string(std::string_view name) {
  if (name == "head") return CameraId::kHead;
  if (name == "left_forearm") return CameraId::kLeftForearm;
  if (name == "right_forearm") return CameraId::kRightForearm;
  return make_error(
      "invalid_argument",
      "unknown camera '" + std::string(name) + "' (expected head, left_forearm or right_forearm)",
      "camera");
}

struct Environment::Impl {
  EnvironmentConfig config;
  Pr2Kinematics kin;
  std::unique_ptr<PhysicsWorld> world;
  std::array<ArmState, 2> arms;
  double head_pan = 0, head_tilt = kDefaultHeadTilt;
  std::vector<SimEvent> events;
  std::uint64_t version = 1;
  int resets = 0;
  std::string last_good_state;
  double last_good_time = -1e9;
  std::uint64_t noise_counter = 0;

  // per object: released and waiting to come to rest
  std::vector<double> rest_since;  // -1 = not tracking
  std::vector<char> prev_broken, prev_detached;

  // rendering (created lazily on the owning thread)
  std::unique_ptr<Renderer> renderer;
  std::vector<std::vector<int>> part_meshes;  // [object][part] mesh id
  int table_mesh = -1;
  struct RobotMeshes {
    int base = -1, torso = -1, head = -1, upper_arm = -1, forearm = -1, palm = -1, finger = -1;
  } robot_mesh;
  std::array<CameraFrame, 3> frames;
  std::array<bool, 3> rendered{};  // frames[c] holds a render
  JpegEncoder jpeg;
  std::vector<DrawItem> draw_items;
  std::vector<Iso> part_pose_scratch;

  explicit Impl(const EnvironmentConfig& c) : config(c), kin(c.torso_lift) {}

  // ---------------------------------------------------------------- setup
  static Status validate(const EnvironmentConfig& c) {
    if (c.time_step <= 0 || c.time_step > 0.02 || !std::isfinite(c.time_step))
      return make_error("invalid_argument", "time_step must be in (0, 0.02] s", "time_step");
    if (c.gripper_force_limit < 1 || c.gripper_force_limit > 200)
      return make_error("invalid_argument", "gripper_force_limit must be 1..200 N",
                        "gripper_force_limit");
    if (c.image_width < 16 || c.image_width > 1920 || c.image_height < 16 || c.image_height > 1080)
      return make_error("invalid_argument", "image size must be 16..1920 x 16..1080",
                        "image_width");
    if (c.cloud_stride < 1 || c.cloud_stride > 8)
      return make_error("invalid_argument", "cloud_stride must be 1..8", "cloud_stride");
    if (c.objects.size() > 64)
      return make_error("invalid_argument", "at most 64 objects per scene", "objects");
    if (c.max_tool_speed <= 0 || c.max_tool_speed > 5 || c.max_tool_turn_rate <= 0 ||
        c.max_tool_turn_rate > 20)
      return make_error("invalid_argument", "tool speeds must be positive (<= 5 m/s, 20 rad/s)",
                        "max_tool_speed");
    std::map<std::string, int> names;
    for (const ObjectSpec& o : c.objects) {
      if (o.parts.empty() || o.name.empty())
        return make_error("invalid_argument", "object '" + o.name + "' has no name or no parts",
                          "objects");
      if (names[o.name]++)
        return make_error("invalid_argument", "duplicate object name '" + o.name + "'", "objects");
    }
    return ok_status();
  }

  void init_world() {
    PhysicsConfig pc;
    pc.time_step = config.time_step;
    pc.solver_iterations = config.solver_iterations;
    pc.quiet_solver_iterations = config.quiet_solver_iterations;
    pc.max_speed = config.blowup_speed;
    pc.contact_islands = config.contact_islands;
    world = std::make_unique<PhysicsWorld>(config.table, pc);
    for (Arm a : {Arm::kLeft, Arm::kRight}) world->set_force_limit(a, config.gripper_force_limit);
  }

  // Radius of an object's footprint (object frame xy), for placement.
  static double footprint_radius(const ObjectSpec& s) {
    const ObjectExtent e = object_extent(s);
    const double rx = std::max(std::abs(e.min.x), std::abs(e.max.x));
    const double ry = std::max(std::abs(e.min.y), std::abs(e.max.y));
    return std::hypot(rx, ry);
  }

  // Footprint of an object on the table: an oriented rectangle in xy.
  struct Footprint {
    Eigen::Vector2d centre;
    Eigen::Vector2d axis[2];  // unit axes
    double half[2];           // half lengths along the axes
  };

  static Footprint footprint(const ObjectSpec& s, double x, double y, double yaw) {
    return footprint(object_extent(s), x, y, yaw);
  }

  // The footprint of an extent (in a z-up frame turned by yaw about z and
  // moved to (x, y)).
  static Footprint footprint(const ObjectExtent& e, double x, double y, double yaw) {
    Footprint f;
    const Eigen::Rotation2Dd r(yaw);
    const Eigen::Vector2d c_obj(0.5 * (e.min.x + e.max.x), 0.5 * (e.min.y + e.max.y));
    f.centre = Eigen::Vector2d(x, y) + r * c_obj;
    f.axis[0] = r * Eigen::Vector2d::UnitX();
    f.axis[1] = r * Eigen::Vector2d::UnitY();
    f.half[0] = 0.5 * (e.max.x - e.min.x);
    f.half[1] = 0.5 * (e.max.y - e.min.y);
    return f;
  }

  // Separating-axis distance between two rectangles (> 0: apart by at least that).
  static double separation(const Footprint& a, const Footprint& b) {
    double best = -1e9;
    const Eigen::Vector2d d = b.centre - a.centre;
    for (const Footprint* f : {&a, &b})
      for (int k = 0; k < 2; ++k) {
        const Eigen::Vector2d n = f->axis[k];
        const double ra =
            a.half[0] * std::abs(a.axis[0].dot(n)) + a.half[1] * std::abs(a.axis[1].dot(n));
        const double rb =
            b.half[0] * std::abs(b.axis[0].dot(n)) + b.half[1] * std::abs(b.axis[1].dot(n));
        best = std::max(best, std::abs(d.dot(n)) - ra - rb);
      }
    return best;
  }

  // Random resting pose: upright with the given yaw; flat objects (book,
  // phone) lie on either face, so their views differ front / back.
  Iso rest_pose(const ObjectSpec& s, std::mt19937_64& rng, double x, double y, double yaw) {
    Iso t = translation(x, y, config.table.top_z + 0.001);
    t.rotate(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
    const ObjectExtent e = object_extent(s);
    const double height = e.max.z - e.min.z;
    const double flat = std::min(e.max.x - e.min.x, e.max.y - e.min.y);
    if (height < 0.35 * flat && std::uniform_real_distribution<double>(0, 1)(rng) < 0.5) {
      // flipped about the object's x axis: the top face lies on the table
      t.translation().z() += height;
      t.rotate(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()));
      // the footprint mirrors in y: shift so it stays where it was planned
      t.translation() += t.linear() * Eigen::Vector3d(0, -(e.min.y + e.max.y), 0);
    }
    return t;
  }

  // How an object of a scene with varied poses lies: its tilt (object
  // frame into a z-up frame, any yaw after it) and its extent so tilted.
  struct RestChoice {
    Eigen::Quaterniond tilt = Eigen::Quaterniond::Identity();
    ObjectExtent extent;
  };

  DropTestOptions drop_options() const {
    DropTestOptions o;
    o.time_step = config.time_step;
    return o;
  }

  static RestChoice tilted(const ObjectSpec& s, const Eigen::Quaterniond& tilt) {
    return {tilt, posed_extent(s, tilt)};
  }

  // Draws how object s lies (varied poses; sim::draw_resting_tilt).
  // `fallback`: the most stable pose for "faces" and "free" (an object that
  // did not stay on the table).
  RestChoice choose_rest(const ObjectSpec& s, std::mt19937_64& rng, bool fallback) const {
    return tilted(s, draw_resting_tilt(s, rng, fallback, drop_options()));
  }

  // Object frame in base_link for a chosen rest at (x, y) turned by yaw:
  // its lowest point 1 mm above the table top.
  Iso varied_pose(const RestChoice& c, double x, double y, double yaw) const {
    Iso t = translation(x, y, config.table.top_z + 0.001 - c.extent.min.z);
    t.rotate(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
    t.rotate(c.tilt);
    return t;
  }

  // Places the given objects at random free spots (largest first) avoiding
  // the objects in `keep`. Footprints stay kPlacementGap apart; when no free spot
  // is found the roomiest candidate is used. With varied poses each object
  // first draws how it lies (choose_rest) and the footprint of that pose is
  // what is placed.
  void place_objects(const std::vector<int>& which, const std::vector<int>& keep,
                     std::uint64_t seed, bool fallback = false) {
    std::mt19937_64 rng(seed);
    const TableGeometry& tb = config.table;
    std::vector<Footprint> occupied;
    for (int i : keep) {
      const Iso p = world->observation(i).pose;
      if (config.varied_poses) {
        // the table-aligned box around it as it lies
        const ObjectExtent e = posed_extent(world->object_spec(i), Eigen::Quaterniond(p.linear()));
        occupied.push_back(footprint(e, p.translation().x(), p.translation().y(), 0.0));
        continue;
      }
      const Eigen::Vector3d xa = p.linear().col(0);
      occupied.push_back(footprint(world->object_spec(i), p.translation().x(), p.translation().y(),
                                   std::atan2(xa.y(), xa.x())));
    }
    std::vector<int> order = which;
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return footprint_radius(world->object_spec(a)) > footprint_radius(world->object_spec(b));
    });
    // the reachable band of the table (its far part is beyond the arms)
    const double x_lo = tb.x_near + 0.05, x_hi = std::min(tb.x_far - 0.05, tb.x_near + 0.50);
    const double y_lo = tb.y_right + 0.05, y_hi = tb.y_left - 0.05;
    std::uniform_real_distribution<double> ux(x_lo, x_hi), uy(y_lo, y_hi), uyaw(-kPi, kPi);
    const CameraIntrinsics head_k = kinect_intrinsics();
    const Iso head_pose = kin.head_camera_optical(0.0, kDefaultHeadTilt);
    for (int i : order) {
      const ObjectSpec& s = world->object_spec(i);
      RestChoice rest;
      if (config.varied_poses) rest = choose_rest(s, rng, fallback);
      const ObjectExtent extent = config.varied_poses ? rest.extent : object_extent(s);
      double best_sep = -1e9, bx = 0.5 * (x_lo + x_hi), by = 0, byaw = 0;
      for (int attempt = 0; attempt < 4000; ++attempt) {
        const double x = ux(rng), y = uy(rng), yaw = uyaw(rng);
        const Footprint f = footprint(extent, x, y, yaw);
        // the footprint must lie on the table
        bool inside = true;
        for (int cx : {-1, 1})
          for (int cy : {-1, 1}) {
            const Eigen::Vector2d c =
                f.centre + cx * f.half[0] * f.axis[0] + cy * f.half[1] * f.axis[1];
            inside = inside && c.x() > tb.x_near + 0.01 && c.x() < tb.x_far - 0.01 &&
                     c.y() > tb.y_right + 0.01 && c.y() < tb.y_left - 0.01;
          }
        if (!inside) continue;
        // within reach of the nearer shoulder (angled grasps at the far side)
        if (std::hypot(x - 0.05, std::abs(y) - 0.188) > 0.75) continue;
        // and seen whole by the head camera in its default pose (with
        // varied poses its top corners too: a phone on its edge stands tall)
        bool visible = true;
        const int levels = config.varied_poses ? 2 : 1;
        for (int level = 0; level < levels; ++level)
          for (int cx : {-1, 1})
            for (int cy : {-1, 1}) {
              const Eigen::Vector2d c =
                  f.centre + cx * f.half[0] * f.axis[0] + cy * f.half[1] * f.axis[1];
              const double z = tb.top_z + (level ? extent.max.z - extent.min.z : 0.0);
              const std::optional<Eigen::Vector2d> px =
                  project_world(head_k, head_pose, Eigen::Vector3d(c.x(), c.y(), z));
              visible = visible && px && px->x() > 4 && px->x() < head_k.width - 4 && px->y() > 4 &&
                        px->y() < head_k.height - 4;
            }
        if (!visible) continue;
        double sep = 1.0;
        for (const Footprint& o : occupied) sep = std::min(sep, separation(f, o));
        if (sep > best_sep) {
          best_sep = sep;
          bx = x;
          by = y;
          byaw = yaw;
        }
        if (sep > kPlacementGap) break;
      }
      occupied.push_back(footprint(extent, bx, by, byaw));
      world->reset_object(i, config.varied_poses ? varied_pose(rest, bx, by, byaw)
                                                 : rest_pose(s, rng, bx, by, byaw));
    }
  }

  // Varied poses, after the settling physics: an object that did not stay
  // on the table (rolled or tipped off) is placed again in its most stable
  // pose; at most two rounds. Returns the objects still off the table.
  int keep_varied_objects_on_table(std::uint64_t seed) {
    const TableGeometry& tb = config.table;
    std::vector<int> off;
    for (int round = 0; round < 3; ++round) {
      off.clear();
      std::vector<int> on;
      for (int i = 0; i < world->object_count(); ++i) {
        const ObjectObservation& o = world->observation(i);
        const Eigen::Vector3d p = o.pose.translation();
        const bool stays =
            o.touches_table && tb.over_table(p.x(), p.y()) && o.bottom_z < tb.top_z + 0.02;
        (stays ? on : off).push_back(i);
      }
      if (off.empty() || round == 2) break;
      place_objects(off, on, seed * 7919 + round + 1, true);
      run_physics_seconds(0.5);
    }
    return static_cast<int>(off.size());
  }

  void reset_robot() {
    for (Arm a : {Arm::kLeft, Arm::kRight}) {
      ArmState& s = arms[static_cast<int>(a)];
      s.q = Pr2Kinematics::ready_pose(a);
      s.tool = s.goal = kin.tool_pose(a, s.q);
      s.q_goal = s.q;
      s.moving = false;
      s.ev = ArmEvents{};
      world->place_gripper(a, s.tool, kGripperMaxOpening);
    }
    head_pan = 0;
    head_tilt = kDefaultHeadTilt;
  }

  void run_physics_seconds(double seconds) {
    const int n = static_cast<int>(std::ceil(seconds / config.time_step));
    for (int i = 0; i < n; ++i) world->step();
  }

  // --------------------------------------------------------------- control
  Result<ArmCommandReply> set_target(Arm arm, const Pose& target) {
    if (!target.frame.empty() && target.frame != kBaseFrame)
      return make_error("invalid_argument",
                        "gripper targets must be in base_link, not '" + target.frame + "'",
                        "frame");
    const char* axes[3] = {"position.x", "position.y", "position.z"};
    const double p[3] = {target.position.x, target.position.y, target.position.z};
    const double lo[3] = {config.workspace.min.x, config.workspace.min.y, config.workspace.min.z};
    const double hi[3] = {config.workspace.max.x, config.workspace.max.y, config.workspace.max.z};
    for (int k = 0; k < 3; ++k) {
      if (!std::isfinite(p[k]))
        return make_error("invalid_argument", "not a finite number", axes[k]);
      if (p[k] < lo[k] || p[k] > hi[k])
        return make_error("out_of_range",
                          "outside the workspace [" + std::to_string(lo[k]) + ", " +
                              std::to_string(hi[k]) + "] m",
                          axes[k]);
    }
    if (!is_finite(target.orientation))
      return make_error("invalid_argument", "not a finite number", "orientation");
    const Eigen::Quaterniond q = to_eigen(target.orientation);
    if (q.norm() < 0.5 || q.norm() > 2.0)
      return make_error(
          "invalid_argument",
          "orientation must be a unit quaternion (norm " + std::to_string(q.norm()) + ")",
          "orientation");
    Iso goal = to_isometry(target);
    ArmCommandReply reply;
    // keep every finger and palm corner above the table top
    const TableGeometry& tb = config.table;
    if (goal.translation().x() > tb.x_near - 0.15 && goal.translation().x() < tb.x_far + 0.15 &&
        goal.translation().y() > tb.y_right - 0.15 && goal.translation().y() < tb.y_left + 0.15) {
      double lowest = 1e9;
      const GripperState& gs = world->gripper(arm);
      for (const Eigen::Vector3d& c : gripper_corners(world->gripper_geometry(), gs.opening))
        lowest = std::min(lowest, (goal * c).z());
      const double clearance = tb.top_z + 0.002 - lowest;
      if (clearance > 0) {
        goal.translation().z() += clearance;
        reply.raised_above_table = true;
      }
    }
    ArmState& s = arms[static_cast<int>(arm)];
    const IkResult ik = solve_ik(kin, arm, goal, s.q);
    reply.reachable = ik.reachable;
    reply.position_error = ik.position_error;
    reply.orientation_error = ik.orientation_error;
    reply.target = to_pose(goal);
    reply.reachable_pose = to_pose(ik.reached);
    s.goal = ik.reached;
    s.q_goal = ik.joints;
    s.moving = true;
    s.joint_mode = false;
    return reply;
  }

  // Moves each arm a bounded step towards its goal: along the straight
  // line (position) and the shortest rotation (orientation), followed by IK
  // from the current joints, at most max_tool_speed / max_tool_turn_rate.
  // Where the line cannot be followed (joint limits, singularities) the arm
  // moves in joint space towards the joints found for the goal instead,
  // within the joints' velocity limits.
  void control_arms(double dt) {
    for (Arm a : {Arm::kLeft, Arm::kRight}) {
      ArmState& s = arms[static_cast<int>(a)];
      if (!s.moving) continue;
      ++version;
      const Eigen::Vector3d dp = s.goal.translation() - s.tool.translation();
      const Eigen::Quaterniond q0(s.tool.linear()), q1(s.goal.linear());
      const double angle = q0.angularDistance(q1), dist = dp.norm();
      if (dist < 2e-4 && angle < 2e-3) {
        s.moving = false;
        continue;
      }
      const double frac = std::min({1.0, config.max_tool_speed * dt / std::max(dist, 1e-12),
                                    config.max_tool_turn_rate * dt / std::max(angle, 1e-12)});
      Iso next = Iso::Identity();
      next.translation() = s.tool.translation() + frac * dp;
      next.linear() = q0.slerp(frac, q1).toRotationMatrix();
      IkOptions opt;
      opt.restarts = 0;
      opt.max_iterations = 12;
      opt.position_tolerance = 0.0005;
      opt.orientation_tolerance = 0.01;
      const IkResult ik = s.joint_mode ? IkResult{} : solve_ik(kin, a, next, s.q, opt);
      if (!s.joint_mode && ik.reachable) {
        s.q = ik.joints;
      } else {
        // once the line is lost, go the rest of the way in joint space
        s.joint_mode = true;
        joint_step_towards_goal(a, s, dt);
      }
      s.tool = kin.tool_pose(a, s.q);
      world->set_tool_pose(a, s.tool);
    }
  }

  void joint_step_towards_goal(Arm a, ArmState& s, double dt) {
    const ArmLimits& lim = arm_limits(a);
    ArmJoints dq;
    double frac = 1.0;
    for (int k = 0; k < kArmJoints; ++k) {
      dq[k] = s.q_goal[k] - s.q[k];
      if (lim.joint[k].continuous) dq[k] = std::remainder(dq[k], 2 * kPi);
      if (std::abs(dq[k]) > 1e-12)
        frac = std::min(frac, lim.joint[k].velocity * dt / std::abs(dq[k]));
    }
    ArmJoints next;
    for (int k = 0; k < kArmJoints; ++k) next[k] = s.q[k] + frac * dq[k];
    const Iso tool = kin.tool_pose(a, next);
    const double moved = (tool.translation() - s.tool.translation()).norm();
    const double turned =
        Eigen::Quaterniond(tool.linear()).angularDistance(Eigen::Quaterniond(s.tool.linear()));
    const double scale = std::min({1.0, config.max_tool_speed * dt / std::max(moved, 1e-12),
                                   config.max_tool_turn_rate * dt / std::max(turned, 1e-12)});
    for (int k = 0; k < kArmJoints; ++k) s.q[k] += scale * frac * dq[k];
    if (scale * frac >= 1.0) {
      s.q = s.q_goal;
      s.goal = kin.tool_pose(a, s.q);
    }
  }

  // ---------------------------------------------------------------- events
  SimEvent make_event(SimEventType type, Arm arm, int object) const {
    SimEvent e;
    e.type = type;
    e.sim_time = world->sim_time();
    e.arm = arm;
    e.gripper_opening = world->gripper(arm).opening;
    e.tool_pose = to_pose(arms[static_cast<int>(arm)].tool);
    if (object >= 0) {
      e.object = world->object_spec(object).name;
      e.object_pose = to_pose(world->observation(object).pose);
    }
    return e;
  }

  int held_object(int arm) const {
    int best = -1;
    double best_force = 0;
    for (int i = 0; i < world->object_count(); ++i) {
      const ObjectObservation& o = world->observation(i);
      if (o.finger_contact[arm][0] && o.finger_contact[arm][1]) {
        const double f = o.finger_force[arm][0] + o.finger_force[arm][1];
        if (best < 0 || f > best_force) {
          best = i;
          best_force = f;
        }
      }
    }
    return best;
  }

  void detect_events() {
    const double t = world->sim_time();
    const TableGeometry& tb = config.table;
    for (Arm arm : {Arm::kLeft, Arm::kRight}) {
      const int a = static_cast<int>(arm);
      ArmEvents& ev = arms[a].ev;
      const GripperState& gs = world->gripper(arm);
      const double tool_z = arms[a].tool.translation().z();
      ev.held = held_object(a);

      // a commanded open/close finishes when the fingers stop moving
      if (!ev.motion_done) {
        if (std::abs(gs.opening - ev.last_opening) > 0.0002) ev.still_since = t;
        if (t - ev.still_since >= kSettleSeconds ||
            std::abs(gs.opening - gs.commanded_opening) < 0.0005) {
          ev.motion_done = true;
          events.push_back(
              make_event(ev.closed ? SimEventType::kGripperClosed : SimEventType::kGripperOpened,
                         arm, ev.held));
          if (ev.closed) {
            ev.close_tool_z = tool_z;
            ev.close_tool = arms[a].tool;
            ev.attempt_open = true;
          }
        }
      }
      ev.last_opening = gs.opening;

      // pickup: held by both fingers, bottom >= 5 cm above the table
      if (ev.closed && ev.motion_done && ev.attempt_open && ev.picked < 0 && ev.held >= 0) {
        const ObjectObservation& o = world->observation(ev.held);
        if (o.bottom_z >= tb.top_z + kLiftHeight && !o.touches_table && !o.touches_floor) {
          ev.picked = ev.held;
          ev.attempt_open = false;
          ev.lost_contact_since = -1;
          ev.beyond_table = false;
          rest_since[ev.picked] = -1;
          SimEvent e = make_event(SimEventType::kPickupSucceeded, arm, ev.picked);
          e.close_tool_pose = to_pose(ev.close_tool);
          events.push_back(std::move(e));
        }
      }
      // failure: lifted 5 cm with nothing in the hand
      if (ev.closed && ev.motion_done && ev.attempt_open && ev.picked < 0 && ev.held < 0 &&
          tool_z >= ev.close_tool_z + kLiftHeight) {
        ev.attempt_open = false;
        SimEvent e = make_event(SimEventType::kPickupFailed, arm, -1);
        e.detail = "lifted without holding an object";
        events.push_back(e);
      }
      // while holding a picked object
      if (ev.picked >= 0) {
        const ObjectObservation& o = world->observation(ev.picked);
        const bool over = tb.over_table(o.pose.translation().x(), o.pose.translation().y());
        if (!over && !ev.beyond_table) {
          ev.beyond_table = true;
          events.push_back(make_event(SimEventType::kHeldBeyondTable, arm, ev.picked));
        } else if (over && ev.beyond_table) {
          ev.beyond_table = false;
          events.push_back(make_event(SimEventType::kHeldOverTable, arm, ev.picked));
        }
        const bool touching = o.finger_contact[a][0] || o.finger_contact[a][1];
        if (touching) {
          ev.lost_contact_since = -1;
        } else if (ev.lost_contact_since < 0) {
          ev.lost_contact_since = t;
        } else if (t - ev.lost_contact_since > 0.05) {
          SimEvent e = make_event(SimEventType::kObjectReleased, arm, ev.picked);
          e.detail = ev.closed ? "slipped" : "opened";
          events.push_back(e);
          rest_since[ev.picked] = t;
          ev.picked = -1;
          ev.beyond_table = false;
        }
      }
    }
    // released objects coming to rest; broken / detached parts
    for (int i = 0; i < world->object_count(); ++i) {
      const ObjectObservation& o = world->observation(i);
      if (rest_since[i] >= 0) {
        const bool still = o.linear_velocity.norm() < kRestLinear && o.angular_speed < kRestAngular;
        const bool held = o.finger_contact[0][0] || o.finger_contact[0][1] ||
                          o.finger_contact[1][0] || o.finger_contact[1][1];
        if (!still || held) {
          // moving or touched by a finger: the rest timer starts again (a
          // released object the open gripper still brushes comes to rest
          // once the gripper leaves it)
          rest_since[i] = t;
        } else if (t - rest_since[i] >= kRestSeconds) {
          SimEvent e = make_event(SimEventType::kObjectAtRest, Arm::kRight, i);
          const Eigen::Vector3d p = o.pose.translation();
          e.section = o.touches_table ? tb.section_at(p.x(), p.y()) : -1;
          e.detail = e.section >= 0 ? "on table" : "off the table";
          events.push_back(e);
          rest_since[i] = -1;
        }
      }
      if (o.broken && !prev_broken[i])
        events.push_back(make_event(SimEventType::kObjectBroken, Arm::kRight, i));
      if (o.detached && !prev_detached[i])
        events.push_back(make_event(SimEventType::kPartDetached, Arm::kRight, i));
      prev_broken[i] = o.broken;
      prev_detached[i] = o.detached;
    }
  }

  void set_closed(Arm arm, bool closed, double opening) {
    ArmEvents& ev = arms[static_cast<int>(arm)].ev;
    // reopening after a close that neither lifted nor picked anything = failed pickup
    if (!closed && ev.closed && ev.attempt_open && ev.picked < 0) {
      ev.attempt_open = false;
      SimEvent e = make_event(SimEventType::kPickupFailed, arm, -1);
      e.detail = "reopened without holding an object";
      events.push_back(e);
    }
    if (!closed) ev.attempt_open = false;
    ev.closed = closed;
    ev.motion_done = false;
    ev.still_since = world->sim_time();
    world->command_opening(arm, opening);
  }

  // ---------------------------------------------------------------- stepping
  void step(double seconds) {
    seconds = std::clamp(seconds, 0.0, 60.0);
    const int n = static_cast<int>(std::llround(seconds / config.time_step));
    for (int i = 0; i < n; ++i) {
      control_arms(config.time_step);
      if (!world->step()) {
        recover(world->fault());
        continue;
      }
      if (world->take_motion_flag()) ++version;
      detect_events();
      if (world->sim_time() - last_good_time >= 1.0) {
        last_good_state = save();
        last_good_time = world->sim_time();
      }
    }
  }

  // A blow-up: count it, report it, and rebuild the world from the last good state.
  void recover(std::string why) {  // by value: the world that owns the text is rebuilt
    ++resets;
    const double t = world->sim_time();
    const std::string state = last_good_state;
    init_world();
    for (const ObjectSpec& s : config.objects) world->add_object(s, Iso::Identity());
    if (!state.empty()) {
      (void)restore(state, /*keep_events=*/true);
    } else {
      place_objects(all_indices(), {}, config.seed);
      reset_robot();
    }
    world->set_sim_time(t);
    SimEvent e;
    e.type = SimEventType::kSimulationReset;
    e.sim_time = t;
    e.detail = why;
    events.push_back(e);
    drop_meshes();
    ++version;
  }

  std::vector<int> all_indices() const {
    std::vector<int> v(world->object_count());
    for (int i = 0; i < world->object_count(); ++i) v[i] = i;
    return v;
  }

  // ---------------------------------------------------------------- state
  std::string save() const {
    nlohmann::json j;
    j["version"] = kStateVersion;
    j["sim_time"] = world->sim_time();
    j["torso_lift"] = kin.torso_lift();
    j["head"] = {{"pan", head_pan}, {"tilt", head_tilt}};
    nlohmann::json arms_j = nlohmann::json::array();
    for (int a = 0; a < 2; ++a) {
      arms_j.push_back({{"joints", arms[a].q},
                        {"opening", world->gripper(static_cast<Arm>(a)).commanded_opening},
                        {"closed", arms[a].ev.closed}});
    }
    j["arms"] = arms_j;
    nlohmann::json objs = nlohmann::json::array();
    for (int i = 0; i < world->object_count(); ++i) {
      nlohmann::json parts = nlohmann::json::array();
      for (const PartState& p : world->part_states(i))
        parts.push_back({{"name", p.name},
                         {"pose", pose_json(p.pose)},
                         {"broken", p.broken},
                         {"detached", p.detached}});
      objs.push_back({{"name", world->object_spec(i).name},
                      {"pose", pose_json(world->observation(i).pose)},
                      {"parts", parts}});
    }
    j["objects"] = objs;
    return j.dump();
  }

  Status restore(std::string_view text, bool keep_events) {
    nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object())
      return make_error("invalid_argument", "scene state is not a JSON object", "state");
    if (j.value("version", 0) != kStateVersion)
      return make_error("invalid_argument", "scene state version must be 1", "version");
    if (!j.contains("objects") || !j["objects"].is_array())
      return make_error("invalid_argument", "scene state needs an objects array", "objects");
    // validate everything before changing anything
    struct Planned {
      int index;
      Iso pose;
      std::vector<PartState> parts;
    };
    std::vector<Planned> plan;
    for (const nlohmann::json& o : j["objects"]) {
      if (!o.is_object() || !o.contains("name") || !o["name"].is_string())
        return make_error("invalid_argument", "object entry needs a name", "objects");
      const std::string name = o["name"].get<std::string>();
      int index = -1;
      for (int i = 0; i < world->object_count(); ++i)
        if (world->object_spec(i).name == name) index = i;
      if (index < 0)
        return make_error("not_found", "scene has no object '" + name + "'", "objects");
      Result<Iso> pose =
          pose_from_json(o.value("pose", nlohmann::json()), "objects." + name + ".pose");
      if (!pose) return pose.error();
      Planned p{index, *pose, {}};
      if (o.contains("parts") && o["parts"].is_array())
        for (const nlohmann::json& pj : o["parts"]) {
          PartState ps;
          ps.name = pj.value("name", "");
          Result<Iso> pp =
              pose_from_json(pj.value("pose", nlohmann::json()), "objects." + name + ".parts");
          if (!pp) return pp.error();
          ps.pose = *pp;
          ps.broken = pj.value("broken", false);
          ps.detached = pj.value("detached", false);
          p.parts.push_back(std::move(ps));
        }
      plan.push_back(std::move(p));
    }
    std::array<ArmJoints, 2> joints{};
    std::array<double, 2> openings{kGripperMaxOpening, kGripperMaxOpening};
    if (j.contains("arms") && j["arms"].is_array() && j["arms"].size() == 2) {
      for (int a = 0; a < 2; ++a) {
        const nlohmann::json& aj = j["arms"][a];
        if (!aj.contains("joints") || !aj["joints"].is_array() || aj["joints"].size() != kArmJoints)
          return make_error("invalid_argument", "arm needs 7 joints", "arms");
        for (int k = 0; k < kArmJoints; ++k) {
          if (!aj["joints"][k].is_number())
            return make_error("invalid_argument", "joint values must be numbers", "arms");
          joints[a][k] = aj["joints"][k].get<double>();
          if (!std::isfinite(joints[a][k]))
            return make_error("invalid_argument", "joint values must be finite", "arms");
        }
        openings[a] = std::clamp(aj.value("opening", kGripperMaxOpening), 0.0, kGripperMaxOpening);
      }
    } else {
      joints = {Pr2Kinematics::ready_pose(Arm::kLeft), Pr2Kinematics::ready_pose(Arm::kRight)};
    }
    // apply
    for (const Planned& p : plan) {
      world->reset_object(p.index, p.pose);
      if (!p.parts.empty()) world->restore_parts(p.index, p.parts);
    }
    for (int a = 0; a < 2; ++a) {
      ArmState& s = arms[a];
      s.q = joints[a];
      s.tool = s.goal = kin.tool_pose(static_cast<Arm>(a), s.q);
      s.q_goal = s.q;
      s.moving = false;
      s.ev = ArmEvents{};
      s.ev.closed = openings[a] < kGripperMaxOpening / 2;
      world->place_gripper(static_cast<Arm>(a), s.tool, openings[a]);
    }
    if (j.contains("head") && j["head"].is_object()) {
      head_pan = std::clamp(j["head"].value("pan", 0.0), kHeadPanLimit.lower, kHeadPanLimit.upper);
      head_tilt = std::clamp(j["head"].value("tilt", kDefaultHeadTilt), kHeadTiltLimit.lower,
                             kHeadTiltLimit.upper);
    }
    if (j.contains("sim_time") && j["sim_time"].is_number())
      world->set_sim_time(j["sim_time"].get<double>());
    std::fill(rest_since.begin(), rest_since.end(), -1.0);
    for (int i = 0; i < world->object_count(); ++i) {
      prev_broken[i] = world->observation(i).broken;
      prev_detached[i] = world->observation(i).detached;
    }
    if (!keep_events) events.clear();
    ++version;
    return ok_status();
  }

  // ---------------------------------------------------------------- rendering
  void drop_meshes() { renderer_meshes_valid = false; }
  bool renderer_meshes_valid = false;

  Status ensure_renderer() {
    if (!renderer) {
      Result<std::unique_ptr<Renderer>> r =
          Renderer::create(config.image_width, config.image_height);
      if (!r) return r.error();
      renderer = std::move(r.value());
    }
    if (!renderer_meshes_valid) {
      for (auto& ids : part_meshes)
        for (int id : ids) renderer->remove_mesh(id);
      part_meshes.assign(world->object_count(), {});
      for (int i = 0; i < world->object_count(); ++i)
        for (const PartSpec& p : world->object_spec(i).parts)
          part_meshes[i].push_back(renderer->add_mesh(p.visual));
      if (table_mesh < 0) build_static_meshes();
      renderer_meshes_valid = true;
    }
    return ok_status();
  }

  void build_static_meshes() {
    const TableGeometry& tb = config.table;
    Mesh table;
    const double cx = 0.5 * (tb.x_near + tb.x_far), cy = 0.5 * (tb.y_left + tb.y_right);
    const double hx = 0.5 * (tb.x_far - tb.x_near), hy = 0.5 * (tb.y_left - tb.y_right);
    append_box(table, {hx, hy, tb.thickness / 2}, translation(cx, cy, tb.top_z - tb.thickness / 2),
               {205, 180, 140});
    // section boundary lines (tape, 1.5 cm wide, a hair above the top)
    const Rgb tape{40, 40, 40};
    const double lz = tb.top_z + 0.0005, w = 0.0075;
    for (int r = 0; r <= tb.rows; ++r) {
      const double x = tb.x_near + (tb.x_far - tb.x_near) * r / tb.rows;
      append_box(table, {w, hy, 0.0005},
                 translation(std::clamp(x, tb.x_near + w, tb.x_far - w), cy, lz), tape);
    }
    for (int c = 0; c <= tb.columns; ++c) {
      const double y = tb.y_right + (tb.y_left - tb.y_right) * c / tb.columns;
      append_box(table, {hx, w, 0.0005},
                 translation(cx, std::clamp(y, tb.y_right + w, tb.y_left - w), lz), tape);
    }
    // legs
    for (double x : {tb.x_near + 0.04, tb.x_far - 0.04})
      for (double y : {tb.y_right + 0.04, tb.y_left - 0.04})
        append_box(table, {0.025, 0.025, (tb.top_z - tb.thickness) / 2},
                   translation(x, y, (tb.top_z - tb.thickness) / 2), {150, 120, 90});
    table_mesh = renderer->add_mesh(table);

    const Rgb white{230, 230, 230}, grey{90, 90, 95}, dark{40, 40, 45};
    Mesh base, torso, head, upper, fore, palm, finger;
    append_box(base, {0.33, 0.33, 0.15}, translation(0, 0, 0.18), white);
    robot_mesh.base = renderer->add_mesh(base);
    append_box(torso, {0.15, 0.2, 0.35}, translation(-0.1, 0, -0.2), white);
    robot_mesh.torso = renderer->add_mesh(torso);
    append_box(head, {0.08, 0.12, 0.07}, translation(0.02, 0, 0.02), grey);
    robot_mesh.head = renderer->add_mesh(head);
    append_cylinder(
        upper, 0.055, 0.36,
        [] {
          Iso t = translation(0.2, 0, 0);
          t.rotate(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()));
          return t;
        }(),
        white);
    robot_mesh.upper_arm = renderer->add_mesh(upper);
    append_cylinder(
        fore, 0.045, 0.28,
        [] {
          Iso t = translation(0.16, 0, 0);
          t.rotate(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()));
          return t;
        }(),
        grey);
    robot_mesh.forearm = renderer->add_mesh(fore);
    const GripperGeometry& g = world->gripper_geometry();
    append_box(palm, {0.04, 0.045, 0.025}, translation(g.palm_front_x - 0.04, 0, 0), dark);
    robot_mesh.palm = renderer->add_mesh(palm);
    append_box(finger, {g.finger_length / 2, g.finger_thickness / 2, g.finger_height / 2},
               translation(g.palm_front_x + g.finger_length / 2, 0, 0), {60, 60, 70});
    robot_mesh.finger = renderer->add_mesh(finger);
  }

  void collect_draw_items() {
    draw_items.clear();
    draw_items.push_back({table_mesh, Iso::Identity(), 0});
    const Iso torso = translation(-0.05, 0, 0.739675 + kin.torso_lift());
    draw_items.push_back({robot_mesh.base, Iso::Identity(), kRobotLabel});
    draw_items.push_back({robot_mesh.torso, torso, kRobotLabel});
    draw_items.push_back({robot_mesh.head, kin.head_tilt_link(head_pan, head_tilt), kRobotLabel});
    for (Arm a : {Arm::kLeft, Arm::kRight}) {
      const ArmLinkFrames f = kin.arm_frames(a, arms[static_cast<int>(a)].q);
      draw_items.push_back({robot_mesh.upper_arm, f.upper_arm, kRobotLabel});
      draw_items.push_back({robot_mesh.forearm, f.forearm, kRobotLabel});
      draw_items.push_back({robot_mesh.palm, f.tool, kRobotLabel});
      for (int k = 0; k < 2; ++k) {
        Iso fp = world->finger_pose(a, k);
        fp.translation() += fp.linear().col(1) *
                            ((k == 0 ? 1 : -1) * world->gripper_geometry().finger_thickness / 2);
        draw_items.push_back({robot_mesh.finger, fp, kRobotLabel});
      }
    }
    for (int i = 0; i < world->object_count(); ++i) {
      world->part_poses(i, part_pose_scratch);
      for (std::size_t p = 0; p < part_pose_scratch.size(); ++p)
        draw_items.push_back(
            {part_meshes[i][p], part_pose_scratch[p], static_cast<std::uint16_t>(i + 1)});
    }
  }

  Iso camera_pose(CameraId c) const {
    switch (c) {
      case CameraId::kHead:
        return kin.head_camera_optical(head_pan, head_tilt);
      case CameraId::kLeftForearm:
        return kin.arm_frames(Arm::kLeft, arms[0].q).forearm_camera;
      case CameraId::kRightForearm:
        return kin.arm_frames(Arm::kRight, arms[1].q).forearm_camera;
    }
    return Iso::Identity();
  }

  Result<const CameraFrame*> render(CameraId c, bool depth, bool labels) {
    if (Status s = ensure_renderer(); !s) return s.error();
    collect_draw_items();
    CameraFrame& f = frames[static_cast<int>(c)];
    f.camera = c;
    CameraIntrinsics k = c == CameraId::kHead ? kinect_intrinsics() : forearm_intrinsics();
    if (k.width != config.image_width || k.height != config.image_height) {
      const double sx = double(config.image_width) / k.width,
                   sy = double(config.image_height) / k.height;
      k.fx *= sx;
      k.fy *= sy;
      k.width = config.image_width;
      k.height = config.image_height;
      k.cx = (k.width - 1) / 2.0;
      k.cy = (k.height - 1) / 2.0;
    }
    f.intrinsics = k;
    const Iso pose = camera_pose(c);
    f.camera_pose = to_pose(pose);
    RenderRequest req;
    req.intrinsics = k;
    req.world_from_camera = pose;
    req.want_depth = depth;
    req.want_labels = labels;
    if (Status s = renderer->render(req, draw_items, f.view); !s) return s.error();
    rendered[static_cast<int>(c)] = true;
    f.sim_time = world->sim_time();
    f.scene_version = version;
    return &f;
  }

  Result<HeadViewCapture> capture_head() {
    Result<const CameraFrame*> fr = render(CameraId::kHead, true, true);
    if (!fr) return fr.error();
    HeadViewCapture c;
    c.frame = **fr;
    c.noise_seed = config.seed * 1000003ull + noise_counter++;
    c.depth_noise = config.depth_noise;
    c.segmentation = config.segmentation;
    c.cloud_stride = config.cloud_stride;
    c.object_names.reserve(world->object_count());
    for (int i = 0; i < world->object_count(); ++i)
      c.object_names.push_back(world->object_spec(i).name);
    return c;
  }

  // The noisy cloud of a capture (robot points removed), labels per point.
  static PointCloud capture_cloud(HeadViewCapture& c, std::vector<std::uint16_t>* labels) {
    CameraFrame& f = c.frame;
    apply_depth_noise(f.view.depth_m, f.intrinsics, c.depth_noise, c.noise_seed);
    std::vector<std::uint16_t> point_labels;
    PointCloud cloud = depth_to_cloud(f.view, f.intrinsics, to_isometry(f.camera_pose),
                                      c.cloud_stride, &point_labels);
    // robot self-filter: drop points on the robot's own body
    std::size_t w = 0;
    for (std::size_t i = 0; i < cloud.points.size(); ++i) {
      if (point_labels[i] == kRobotLabel) continue;
      cloud.points[w] = cloud.points[i];
      point_labels[w] = point_labels[i];
      ++w;
    }
    cloud.points.resize(w);
    point_labels.resize(w);
    if (labels) *labels = std::move(point_labels);
    return cloud;
  }

  Result<PointCloud> head_cloud(std::vector<std::uint16_t>* labels) {
    Result<HeadViewCapture> c = capture_head();
    if (!c) return c.error();
    return capture_cloud(*c, labels);
  }
};

Environment::Environment(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Environment::~Environment() = default;

Result<std::unique_ptr<Environment>> Environment::create(const EnvironmentConfig& config) {
  EnvironmentConfig c = config;
  if (c.objects.empty()) c.objects = default_objects();
  if (Status s = Impl::validate(c); !s) return s.error();
  auto impl = std::make_unique<Impl>(c);
  impl->init_world();
  for (const ObjectSpec& s : impl->config.objects) impl->world->add_object(s, Iso::Identity());
  impl->rest_since.assign(impl->world->object_count(), -1.0);
  impl->prev_broken.assign(impl->world->object_count(), 0);
  impl->prev_detached.assign(impl->world->object_count(), 0);
  impl->place_objects(impl->all_indices(), {}, c.seed);
  impl->reset_robot();
  impl->run_physics_seconds(1.0);
  if (c.varied_poses) impl->keep_varied_objects_on_table(c.seed);
  impl->world->set_sim_time(0);
  impl->last_good_state = impl->save();
  impl->last_good_time = 0;
  return std::unique_ptr<Environment>(new Environment(std::move(impl)));
}

const EnvironmentConfig& Environment::config() const {
  return impl_->config;
}
const Pr2Kinematics& Environment::kinematics() const {
  return impl_->kin;
}

Result<ArmCommandReply> Environment::set_gripper_target(Arm arm, const Pose& target) {
  return impl_->set_target(arm, target);
}
void Environment::set_gripper_closed(Arm arm, bool closed) {
  impl_->set_closed(arm, closed, closed ? 0.0 : kGripperMaxOpening);
}
Status Environment::set_gripper_opening(Arm arm, double m) {
  if (!std::isfinite(m) || m < 0 || m > kGripperMaxOpening)
    return make_error("out_of_range", "opening must be 0 .. 0.09 m", "opening");
  impl_->set_closed(arm, m < 0.5 * kGripperMaxOpening, m);
  return ok_status();
}
void Environment::step_head(int pan_steps, int tilt_steps) {
  pan_steps = std::clamp(pan_steps, -100, 100);
  tilt_steps = std::clamp(tilt_steps, -100, 100);
  impl_->head_pan = std::clamp(impl_->head_pan + pan_steps * impl_->config.head_pan_tilt_step,
                               kHeadPanLimit.lower, kHeadPanLimit.upper);
  impl_->head_tilt = std::clamp(impl_->head_tilt + tilt_steps * impl_->config.head_pan_tilt_step,
                                kHeadTiltLimit.lower, kHeadTiltLimit.upper);
  ++impl_->version;
}
Status Environment::set_head(double pan, double tilt) {
  if (!std::isfinite(pan) || pan < kHeadPanLimit.lower || pan > kHeadPanLimit.upper)
    return make_error("out_of_range", "head pan must be -3.007 .. 3.007 rad", "pan");
  if (!std::isfinite(tilt) || tilt < kHeadTiltLimit.lower || tilt > kHeadTiltLimit.upper)
    return make_error("out_of_range", "head tilt must be -0.471 .. 1.396 rad", "tilt");
  impl_->head_pan = pan;
  impl_->head_tilt = tilt;
  ++impl_->version;
  return ok_status();
}

void Environment::step(double seconds) {
  impl_->step(seconds);
}
double Environment::sim_time() const {
  return impl_->world->sim_time();
}
std::vector<SimEvent> Environment::take_events() {
  std::vector<SimEvent> out;
  out.swap(impl_->events);
  return out;
}
int Environment::reset_count() const {
  return impl_->resets;
}
std::uint64_t Environment::scene_version() const {
  return impl_->version;
}
int Environment::awake_object_bodies() const {
  return impl_->world->awake_object_bodies();
}

JointState Environment::joint_state() const {
  JointState j;
  j.torso_lift = impl_->kin.torso_lift();
  j.head_pan = impl_->head_pan;
  j.head_tilt = impl_->head_tilt;
  for (int a = 0; a < 2; ++a) {
    j.arms[a] = impl_->arms[a].q;
    j.openings[a] = impl_->world->gripper(static_cast<Arm>(a)).opening;
  }
  return j;
}

GripperReading Environment::gripper(Arm arm) const {
  const GripperState& g = impl_->world->gripper(arm);
  GripperReading r;
  r.opening = g.opening;
  r.commanded_opening = g.commanded_opening;
  r.closed = impl_->arms[static_cast<int>(arm)].ev.closed;
  r.force_limit = g.force_limit;
  for (int f = 0; f < 2; ++f) std::copy(g.pads[f].begin(), g.pads[f].end(), r.pads[f].begin());
  r.tool_pose = to_pose(impl_->arms[static_cast<int>(arm)].tool);
  r.arm_moving = impl_->arms[static_cast<int>(arm)].moving;
  return r;
}

std::vector<ObjectState> Environment::objects() const {
  std::vector<ObjectState> out;
  const TableGeometry& tb = impl_->config.table;
  for (int i = 0; i < impl_->world->object_count(); ++i) {
    const ObjectObservation& o = impl_->world->observation(i);
    ObjectState s;
    s.name = impl_->world->object_spec(i).name;
    s.label = impl_->world->object_spec(i).label;
    s.truth_label = i + 1;
    s.pose = to_pose(o.pose);
    s.section = tb.section_at(o.pose.translation().x(), o.pose.translation().y());
    s.on_table = o.touches_table;
    for (int a = 0; a < 2; ++a)
      if (o.finger_contact[a][0] && o.finger_contact[a][1]) s.held_by = a;
    s.broken = o.broken;
    s.detached = o.detached;
    out.push_back(std::move(s));
  }
  return out;
}

int Environment::object_count() const {
  return impl_->world->object_count();
}

Result<int> Environment::object_index(std::string_view name) const {
  for (int i = 0; i < impl_->world->object_count(); ++i)
    if (impl_->world->object_spec(i).name == name) return i;
  return make_error("not_found", "no object named '" + std::string(name) + "' in this scene",
                    "object");
}

Result<const CameraFrame*> Environment::render(CameraId camera, bool with_depth, bool with_labels) {
  return impl_->render(camera, with_depth, with_labels);
}

Result<std::vector<std::uint8_t>> Environment::render_jpeg(CameraId camera, int quality) {
  Result<const CameraFrame*> f = impl_->render(camera, false, false);
  if (!f) return f.error();
  return impl_->jpeg.encode_rgb((*f)->view.rgb.data(), (*f)->view.width, (*f)->view.height,
                                quality);
}

const CameraFrame* Environment::last_render(CameraId camera) const {
  const int c = static_cast<int>(camera);
  if (c < 0 || c >= static_cast<int>(impl_->frames.size()) || !impl_->rendered[c]) return nullptr;
  return &impl_->frames[c];
}

Result<PointCloud> Environment::head_cloud(std::vector<std::uint16_t>* labels) {
  return impl_->head_cloud(labels);
}

Result<std::vector<ObjectCluster>> Environment::segment_objects() {
  Result<HeadViewCapture> c = impl_->capture_head();
  if (!c) return c.error();
  return segment_head_view(std::move(*c));
}

Result<HeadViewCapture> Environment::capture_head_view() {
  return impl_->capture_head();
}

Result<std::vector<ObjectCluster>> Environment::segment_head_view(HeadViewCapture capture) {
  const int n = static_cast<int>(capture.object_names.size());
  const CameraFrame& f = capture.frame;
  const std::size_t pixels = static_cast<std::size_t>(f.view.width) * f.view.height;
  if (pixels == 0 || f.view.depth_m.size() != pixels || f.view.labels.size() != pixels)
    return make_error("invalid_argument", "capture lacks depth or label images", "capture");
  std::vector<std::uint16_t> labels;
  PointCloud cloud = Impl::capture_cloud(capture, &labels);
  Result<std::vector<SegmentedObject>> seg = segment_tabletop(cloud, labels, capture.segmentation);
  if (!seg) return seg.error();
  std::vector<ObjectCluster> out;
  for (SegmentedObject& s : *seg) {
    ObjectCluster c;
    if (s.truth_label >= 1 && s.truth_label <= n)
      c.truth_object = capture.object_names[s.truth_label - 1];
    c.segment = std::move(s);
    out.push_back(std::move(c));
  }
  return out;
}

std::string Environment::save_state() const {
  return impl_->save();
}
Status Environment::restore_state(std::string_view json) {
  return impl_->restore(json, false);
}

void Environment::prepare_next_session(std::uint64_t seed) {
  Impl& m = *impl_;
  const TableGeometry& tb = m.config.table;
  std::vector<int> misplaced, kept;
  for (int i = 0; i < m.world->object_count(); ++i) {
    const ObjectObservation& o = m.world->observation(i);
    const Eigen::Vector3d p = o.pose.translation();
    const bool on_table =
        o.touches_table && tb.over_table(p.x(), p.y()) && o.bottom_z < tb.top_z + 0.02;
    if (!on_table || o.broken || o.detached)
      misplaced.push_back(i);
    else
      kept.push_back(i);
  }
  m.reset_robot();
  m.place_objects(misplaced, kept, seed);
  m.run_physics_seconds(0.5);
  if (m.config.varied_poses) m.keep_varied_objects_on_table(seed);
  m.events.clear();
  std::fill(m.rest_since.begin(), m.rest_since.end(), -1.0);
  for (int i = 0; i < m.world->object_count(); ++i) {
    m.prev_broken[i] = m.world->observation(i).broken;
    m.prev_detached[i] = m.world->observation(i).detached;
  }
  m.last_good_state = m.save();
  m.last_good_time = m.world->sim_time();
  ++m.version;
}

}  // namespace grasplab::sim
