// One simulated lab scene: a PR2 facing a table with six sections and ten
// (or more) objects. An Environment is not thread-safe: exactly one thread
// (the environment's worker thread in the server) owns it, including its
// Bullet world, its OSMesa renderer and its JPEG encoder.
//
// Frames: every pose is in base_link (x forward, y left, z up, metres).
// Time: simulated seconds, advanced only by step().
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/sim/camera.hpp"
#include "grasplab/sim/depth_sensor.hpp"
#include "grasplab/sim/events.hpp"
#include "grasplab/sim/object_spec.hpp"
#include "grasplab/sim/pr2_kinematics.hpp"
#include "grasplab/sim/renderer.hpp"
#include "grasplab/sim/segmentation.hpp"
#include "grasplab/sim/table.hpp"

namespace grasplab::sim {

enum class CameraId { kHead = 0, kLeftForearm = 1, kRightForearm = 2 };
std::string_view to_string(CameraId c);
Result<CameraId> camera_from_string(
    std::string_view name);  // "head", "left_forearm", "right_forearm"

// The robot's workspace for commanded gripper poses (base_link, metres).
// Targets outside are rejected with an error naming the coordinate.
struct Workspace {
  Vec3 min{-0.3, -1.2, 0.3};
  Vec3 max{1.4, 1.2, 2.0};
};

struct EnvironmentConfig {
  std::uint64_t seed = 1;           // placement and sensor noise
  std::vector<ObjectSpec> objects;  // empty: the paper's ten default objects
  // false (default): every object stands upright at a random yaw, and flat
  // objects (book, phone) lie on either face: the scenes of the paper's
  // study, exactly as they always were. true: each object lies as its
  // ObjectSpec::resting declares (upright; a stable pose from drop tests,
  // drawn by its frequency; or wherever a drop from a random orientation
  // settled), placed by the footprint of that pose; an object that does not
  // stay on the table is placed again in its most stable pose
  // (docs/object-description.md, "Resting poses").
  bool varied_poses = false;
  TableGeometry table;
  Workspace workspace;
  double torso_lift = 0.30;        // m, 0 .. 0.33
  double time_step = 1.0 / 240.0;  // s, physics step
  int solver_iterations = 40;
  // while neither gripper is near anything (free air), 1 .. solver_iterations
  int quiet_solver_iterations = 10;
  double blowup_speed = 20.0;  // m/s: a body faster than this counts as a blow-up
  // Simulation islands joined only by bodies in contact, so objects at rest
  // sleep (docs/architecture.md); false = Bullet's default islands (every
  // pair of overlapping bounding boxes), for comparison.
  bool contact_islands = true;
  double gripper_force_limit = 40.0;  // N per finger, 1 .. 200
  double max_tool_speed = 0.5;        // m/s the tool frame moves towards its target
  double max_tool_turn_rate = 2.0;    // rad/s
  double head_pan_tilt_step = 0.1;    // rad per head step command (arrow key)
  int image_width = 640;              // camera images, pixels
  int image_height = 480;
  // Kinect-like depth noise; edge pixels drop out with probability 0.35
  // (thin rims and handles keep enough points to stay one cluster).
  DepthNoiseModel depth_noise = [] {
    DepthNoiseModel m;
    m.edge_dropout = 0.35;
    return m;
  }();
  // Table-top segmentation; clusters join points within 3.5 cm so a bowl's
  // rim and its far wall, parted by what the rim hides, stay one object
  // (objects are placed at least 4.5 cm apart).
  SegmentationParams segmentation = [] {
    SegmentationParams p;
    p.cluster_tolerance_m = 0.035;
    return p;
  }();
  // Pixel stride for depth -> cloud (1..8). Stride 2 segments ~3x faster,
  // but thin rims then split more often (16 of 20 seeds clean vs 19 of 20);
  // segmentation runs only when the scene settled, so quality wins.
  int cloud_stride = 1;
};

// Reply to a gripper target: where the arm will go.
struct ArmCommandReply {
  bool reachable = false;           // IK met 2 mm / 2 degrees
  bool raised_above_table = false;  // target lifted so the fingers stay above the table
  double position_error = 0;        // m between (adjusted) target and reachable pose
  double orientation_error = 0;     // rad
  Pose target;                      // the accepted target (after the table adjustment)
  Pose reachable_pose;              // where the tool frame will end up
};

struct GripperReading {
  double opening = 0;            // m between the pads
  double commanded_opening = 0;  // m
  bool closed = false;           // last command was "close"
  double force_limit = 0;        // N
  // Pressure arrays (N per cell), [0] = finger on the tool frame's +y side.
  // kPadRows x kPadColumns cells, row-major, row 0 nearest the palm.
  static constexpr int kRows = 5;
  static constexpr int kColumns = 3;
  std::array<std::array<float, kRows * kColumns>, 2> pads{};
  Pose tool_pose;           // tool frame in base_link
  bool arm_moving = false;  // the arm is still travelling to its target
};

struct JointState {
  double torso_lift = 0;
  double head_pan = 0, head_tilt = 0;
  std::array<ArmJoints, 2> arms{};   // [kLeft], [kRight]
  std::array<double, 2> openings{};  // m
};

// Ground truth of an object, for evaluation and tests only (never shown to
// participants, never used by the learning core's inputs).
struct ObjectState {
  std::string name;
  std::string label;
  int truth_label = 0;    // 1-based, as in rendered label images and clusters
  Pose pose;              // object frame in base_link
  int section = -1;       // table section under its centre, -1 off the table
  bool on_table = false;  // resting on (touching) the table
  int held_by = -1;       // arm index holding it (both fingers in contact), -1 none
  bool broken = false;
  bool detached = false;
};

// A camera image rendered on demand; buffers are owned by the Environment
// and reused (valid until the next render of the same camera).
struct CameraFrame {
  CameraId camera = CameraId::kHead;
  CameraIntrinsics intrinsics;
  Pose camera_pose;   // optical frame in base_link
  RenderedView view;  // rgb (+ depth, labels when asked)
  double sim_time = 0;
  std::uint64_t scene_version = 0;
};

// What the table-top segmentation needs from one head-camera render, copied
// out so that the expensive half (depth noise, depth -> cloud, PCL
// segmentation: 40-80 ms on this machine) can run on another thread while
// the environment's own thread goes on (Environment::capture_head_view,
// segment_head_view).
struct HeadViewCapture {
  CameraFrame frame;                      // head camera, with depth and labels
  std::uint64_t noise_seed = 0;           // depth noise of this capture
  DepthNoiseModel depth_noise;            // the environment's
  SegmentationParams segmentation;        // the environment's
  int cloud_stride = 1;                   // the environment's
  std::vector<std::string> object_names;  // by truth label - 1
};

// A segmented object cluster from the head camera with its ground truth.
struct ObjectCluster {
  SegmentedObject segment;   // cloud in base_link, truth label and share
  std::string truth_object;  // object name of truth_label, empty if none
};

class Environment {
 public:
  // Builds the scene: objects at random non-overlapping resting poses from
  // config.seed, settled by one second of physics. Errors: invalid config
  // (field named), duplicate object names.
  static Result<std::unique_ptr<Environment>> create(const EnvironmentConfig& config);
  ~Environment();
  Environment(const Environment&) = delete;
  Environment& operator=(const Environment&) = delete;

  const EnvironmentConfig& config() const;
  const Pr2Kinematics& kinematics() const;

  // --- commands (validated; a rejected command changes nothing) ---
  // Tool frame target in base_link. Errors: non-finite numbers, a frame
  // other than base_link, a zero quaternion, a position outside the
  // workspace (field "position.x" etc. with the allowed range).
  Result<ArmCommandReply> set_gripper_target(Arm arm, const Pose& target);
  // Open (to the full 0.09 m) or close (squeezing with the force limit).
  void set_gripper_closed(Arm arm, bool closed);
  // Opening target in metres (0 .. 0.09). Errors outside that range.
  Status set_gripper_opening(Arm arm, double metres);
  // Head: steps of config.head_pan_tilt_step (positive pan = left, positive
  // tilt = down), clamped to the joint limits; or absolute angles.
  void step_head(int pan_steps, int tilt_steps);
  Status set_head(double pan, double tilt);

  // --- time ---
  // Advances the simulation by `seconds` (rounded to whole physics steps,
  // 0 .. 60 s per call).
  void step(double seconds);
  double sim_time() const;
  // Events since the last call, oldest first.
  std::vector<SimEvent> take_events();
  // Number of physics blow-ups detected and repaired since creation.
  int reset_count() const;
  // Increases whenever something visible changed (an object moved, the
  // robot moved); a stream renders only when this differs from its last.
  std::uint64_t scene_version() const;
  // Object bodies (an object's parts count one each) the physics still
  // solves, i.e. not asleep; 0 on a table at rest.
  int awake_object_bodies() const;

  // --- state ---
  JointState joint_state() const;
  GripperReading gripper(Arm arm) const;
  std::vector<ObjectState> objects() const;
  int object_count() const;
  Result<int> object_index(std::string_view name) const;

  // --- sensors ---
  // Renders a camera (OSMesa; the renderer is created on first use on the
  // calling thread, which must then stay the same).
  Result<const CameraFrame*> render(CameraId camera, bool with_depth, bool with_labels);
  // Renders and encodes a JPEG (quality 1..100).
  Result<std::vector<std::uint8_t>> render_jpeg(CameraId camera, int quality);
  // The camera model (intrinsics, optical-frame pose in base_link) of the
  // camera's last render (render or render_jpeg); nullptr before the first.
  const CameraFrame* last_render(CameraId camera) const;
  // Head camera depth with Kinect noise -> cloud -> robot self-filter ->
  // table-top segmentation. One cluster per visible object.
  Result<std::vector<ObjectCluster>> segment_objects();
  // segment_objects() in two halves: capture_head_view() renders on this
  // environment's thread (the GL context's) and advances the noise seed
  // exactly as segment_objects() does; segment_head_view() runs on any
  // thread, touches no environment, and returns what segment_objects()
  // would have.
  Result<HeadViewCapture> capture_head_view();
  static Result<std::vector<ObjectCluster>> segment_head_view(HeadViewCapture capture);
  // The noisy head-camera point cloud of the whole scene (base_link), the
  // input of segment_objects; labels per point when asked.
  Result<PointCloud> head_cloud(std::vector<std::uint16_t>* labels = nullptr);

  // --- scene state ---
  // Serialises object poses, part states, robot joints and time as JSON.
  std::string save_state() const;
  // Restores a saved state. Errors: malformed JSON, unknown objects, bad
  // numbers; nothing changes on error.
  Status restore_state(std::string_view json);
  // Between sessions: objects off the table (or broken / missing parts) are
  // returned to free spots, the robot goes to its ready pose, the gripper
  // opens, the event queue is cleared. Objects on the table stay put.
  void prepare_next_session(std::uint64_t seed);

 private:
  struct Impl;
  explicit Environment(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace grasplab::sim
