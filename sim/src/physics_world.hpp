// The Bullet world of one lab scene: the table, the objects (with their
// parts, regional friction, detachable, fragile and hinged parts) and the
// two PR2 grippers (a kinematic palm that follows the arm's tool frame and
// two force-limited, dynamically simulated fingers). Private to sim/: no
// Bullet type appears in sim's public headers.
//
// Frames: everything in base_link (= world). Units: SI.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "grasplab/sim/object_spec.hpp"
#include "grasplab/sim/pr2_kinematics.hpp"
#include "grasplab/sim/table.hpp"

namespace grasplab::sim {

// Fingertip pressure array of one finger pad: rows along the approach axis
// (row 0 nearest the palm), columns across the pad height. Newtons per cell.
inline constexpr int kPadRows = 5;
inline constexpr int kPadColumns = 3;
using PadPressure = std::array<float, kPadRows * kPadColumns>;

struct GripperGeometry {
  // Finger box in the finger's own frame, whose origin is on the inner pad
  // face at the tool frame's x = 0; the finger extends along -x.
  double finger_length = 0.11;     // m along x, from x = -0.10 to +0.01 of the tool frame
  double finger_thickness = 0.01;  // m along y
  double finger_height = 0.024;    // m along z
  double pad_length = 0.04;        // m: the sensing pad covers x in [-0.03, 0.01]
  double palm_front_x = -0.10;     // m in tool frame: fingers start here
  double finger_mass = 0.1;        // kg
};

struct GripperState {
  double opening = 0.09;  // m between the pads, measured
  double commanded_opening = 0.09;
  double force_limit = 40.0;          // N, the motor's maximum squeeze
  std::array<PadPressure, 2> pads{};  // [0] = +y finger, [1] = -y finger
  std::array<double, 2> pad_force{};  // N, total normal force per finger
};

// Per-object observation after a step.
struct ObjectObservation {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // object frame (root part) in base_link
  Eigen::Vector3d linear_velocity = Eigen::Vector3d::Zero();
  double angular_speed = 0;
  double bottom_z = 0;  // lowest point of the object's bounding box, m
  bool touches_table = false;
  bool touches_floor = false;
  // contact with the fingers of each arm: [arm][finger]
  std::array<std::array<bool, 2>, 2> finger_contact{};
  std::array<std::array<double, 2>, 2> finger_force{};  // N, normal force
  bool broken = false;                                  // a fragile part broke
  bool detached = false;                                // a detachable part came off
};

struct PartState {
  std::string name;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // part frame in base_link
  bool broken = false;
  bool detached = false;
};

struct PhysicsConfig {
  double time_step = 1.0 / 240.0;  // s
  int solver_iterations = 40;
  // Iterations for a step that follows one in which neither gripper came
  // within Bullet's contact threshold of anything (the gripper in free air,
  // objects resting or falling on their own). Bullet's default of 10 holds
  // resting contacts; the full count is for fingers squeezing an object.
  int quiet_solver_iterations = 10;
  double max_speed = 20.0;         // m/s: faster = blow-up
  double max_angular_speed = 300;  // rad/s
  // Simulation islands joined only by bodies in contact (objects at rest
  // sleep); false = Bullet's default, joined by overlapping bounding boxes.
  bool contact_islands = true;
};

class PhysicsWorld {
 public:
  PhysicsWorld(const TableGeometry& table, const PhysicsConfig& config);
  ~PhysicsWorld();
  PhysicsWorld(const PhysicsWorld&) = delete;
  PhysicsWorld& operator=(const PhysicsWorld&) = delete;

  // Adds an object resting with its object frame at `pose`. Returns its index.
  int add_object(const ObjectSpec& spec, const Eigen::Isometry3d& pose);
  int object_count() const;
  const ObjectSpec& object_spec(int index) const;

  // Places an object (and its parts, reattached and unbroken) at `pose` with
  // zero velocity.
  void reset_object(int index, const Eigen::Isometry3d& pose);
  // Restores individual part poses and flags (from a saved scene state).
  void restore_parts(int index, const std::vector<PartState>& parts);
  std::vector<PartState> part_states(int index) const;

  // Moves the kinematic palm so the arm's tool frame is at `tool_pose` at the
  // end of the next step (the velocity follows from the motion).
  void set_tool_pose(Arm arm, const Eigen::Isometry3d& tool_pose);
  // Teleports the gripper (no sweeping motion), fingers at `opening`.
  void place_gripper(Arm arm, const Eigen::Isometry3d& tool_pose, double opening);
  void command_opening(Arm arm, double opening_m);  // 0 .. kGripperMaxOpening
  void set_force_limit(Arm arm, double newtons);
  const GripperState& gripper(Arm arm) const;
  Eigen::Isometry3d finger_pose(Arm arm, int finger) const;  // finger frame in base_link
  const GripperGeometry& gripper_geometry() const;

  // Advances one fixed time step and refreshes observations. Returns false if
  // the step produced non-finite or exploding state (the caller restores).
  bool step();
  double sim_time() const;
  void set_sim_time(double t);

  const ObjectObservation& observation(int index) const;
  // Description of the last blow-up ("nan in body cup", ...).
  const std::string& fault() const;
  // True when any object body is awake (moving) or a gripper moved since the
  // last call; used to decide whether a new frame must be rendered.
  bool take_motion_flag();
  // Object bodies (parts included) Bullet still solves: not asleep.
  int awake_object_bodies() const;

  // World poses of every part body of an object, in PartSpec order.
  void part_poses(int index, std::vector<Eigen::Isometry3d>& out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace grasplab::sim
