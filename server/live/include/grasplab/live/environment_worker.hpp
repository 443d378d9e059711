// EnvironmentWorker: the one thread that owns one simulated lab scene
// (sim::Environment with its Bullet world, OSMesa context and JPEG encoder,
// all created on that thread) and the study rules of the session bound to
// it. SPEC §1 threading model:
//   - I/O threads call submit() (never blocks: a full bounded queue answers
//     "busy" at once) and read frames from latest-wins slots.
//   - The worker steps physics in real time (chunks of `chunk_seconds`),
//     applies commands, feeds simulator events to the study rules, renders
//     subscribed cameras only when the scene changed (at most at the
//     requested fps) and publishes each frame into its camera's slot (one
//     frame per camera: a slow reader gets fewer frames, memory stays
//     bounded).
//   - Replies and events are delivered through callbacks on the worker
//     thread, in order, never dropped; callbacks must not block (post to
//     the connection's strand).
//   - Database writes go through storage::DbWriter (off the I/O threads);
//     a pickup is announced only after its demonstration committed.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "grasplab/core/clock.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/live/binary_frames.hpp"
#include "grasplab/live/protocol.hpp"
#include "grasplab/live/study_rules.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/storage/db_writer.hpp"

namespace grasplab::live {

inline constexpr int kCameraCount = 3;

struct WorkerOptions {
  sim::EnvironmentConfig environment;  // the scene (seed, objects ...)
  std::int64_t environment_id = 0;     // storage id (0: not stored)
  double chunk_seconds = 1.0 / 30.0;   // simulated seconds per loop turn, 1/240 .. 0.5
  // Simulated seconds per wall second: 1 = real time, 4 = four times faster,
  // 0 = as fast as the CPU allows (tests).
  double speed = 1.0;
  std::size_t queue_capacity = 64;  // commands waiting, 1..4096
  // Simulated seconds without a visible change (grippers open, arms still)
  // before the scene counts as at rest and is segmented (object clouds,
  // demonstration views); 0..5, at least one chunk counts. A head turned key by key
  // (steps every ~50-250 ms) is not at rest between the steps: each rest
  // segmentation costs a render and 40-80 ms of PCL, and its cloud frame
  // (~100 KB) is a second's worth of a 1 Mbit/s link.
  double rest_seconds = 0.3;
  storage::DbWriter* writer = nullptr;  // may be null (nothing stored); must outlive the worker
  const Clock* clock = nullptr;         // idle timers and slot ends; null = system clock
  // Tests that assert a physical outcome: physics moves only through
  // advance() (speed is then ignored), so where a command lands in
  // simulated time does not depend on thread scheduling, and a rest
  // segmentation finishes before the turn that started it ends.
  bool manual_stepping = false;
  std::int64_t time_remaining_interval_ms = 30'000;  // time_remaining events
};

// What begin_session needs to know about the participant.
struct SessionInfo {
  std::int64_t session_id = 0;  // storage participant session (0: not stored)
  std::int64_t user_id = 0;
  std::int64_t condition_id = 0;
  FeedbackLevel feedback = FeedbackLevel::none;
  std::uint64_t rules_seed = 1;                 // phrase and section choice
  std::optional<std::string> scene_state_json;  // persisted scene to restore
  std::int64_t scene_state_version = 0;         // its storage version (optimistic save)
  std::int64_t ends_at_ms = 0;                  // slot end (Clock ms); 0 = no end
  std::string completion_code;                  // sent in session_end (placeholder from the caller)
  // Score conditions: the participant's standing on the study's
  // leaderboard with this final score, {"rank": 1-based, "participants": n},
  // added to session_end. Called once on the worker thread at the end (a
  // short database read); null = no rank.
  std::function<nlohmann::json(std::int64_t final_score)> final_standing;
};

// A published frame: the complete binary WebSocket message (header + payload).
struct PublishedFrame {
  std::shared_ptr<const std::vector<std::uint8_t>> bytes;
  std::uint32_t sequence = 0;  // 0 = nothing published yet
};

// State the worker publishes after every loop turn (thread-safe copy).
struct WorkerSnapshot {
  double sim_time = 0;
  std::uint64_t scene_version = 0;
  std::array<bool, 2> arm_moving{};  // [left, right]
  std::array<bool, 2> closed{};
  std::uint64_t loops = 0;
  bool session_active = false;
  std::int64_t score = 0;
  StudyMeasures measures;
  std::uint64_t frames_rendered = 0;
  std::uint64_t clouds_published = 0;
  std::uint64_t commands_busy = 0;
  std::uint64_t event_log_dropped = 0;  // event log writes refused by a busy DbWriter
  std::int64_t ends_at_ms = 0;          // the bound session's slot end (Clock ms); 0 = none
};

// Where the time of a response went: a command that moved a scene at rest,
// from its arrival in submit() to its frame in the camera's slot (ms, wall).
struct ResponseTiming {
  double queued_ms = 0;  // submit() -> the worker's turn took it
  double turn_ms = 0;    // -> the render began (the command, the physics step)
  double render_ms = 0;  // -> rendered, encoded and published
  double total_ms() const { return queued_ms + turn_ms + render_ms; }
};

class EnvironmentWorker {
 public:
  using TextSink = std::function<void(const std::string& json)>;
  using FrameNotify = std::function<void(FrameKind kind, int camera, std::uint32_t sequence)>;

  // Starts the thread, which creates the Environment; returns once it is
  // ready or with the creation error.
  static Result<std::unique_ptr<EnvironmentWorker>> start(WorkerOptions options);
  ~EnvironmentWorker();  // stops and joins (an active session is ended first)
  EnvironmentWorker(const EnvironmentWorker&) = delete;
  EnvironmentWorker& operator=(const EnvironmentWorker&) = delete;

  // Queues a validated command. `reply` receives its ack or error (exactly
  // once, on the worker thread). Errors at once (reply not called): "busy"
  // when the queue is full, "stopped" after stop().
  Status submit(const Command& command, TextSink reply);

  // The ack of a heartbeat, answered on the caller's thread from the
  // latest snapshot (never queued, never "busy"): sim_time, server_time_ms
  // and, inside a slot, time_remaining_ms.
  std::string heartbeat_ack(std::int64_t command_id) const;

  // Manual stepping only (WorkerOptions::manual_stepping): steps the world
  // `sim_seconds` (0 .. 600, rounded to physics steps) in turns of at most
  // one chunk, each handling commands queued before it, sim events and the
  // study rules like a paced turn; blocks until done and returns the
  // simulated time then (s). Errors: invalid_state (not in manual mode),
  // out_of_range, stopped.
  Result<double> advance(double sim_seconds);

  // Listeners receive every event of the bound session (participant and
  // spectators alike) and frame notifications. Thread-safe.
  int add_listener(TextSink events, FrameNotify frames = nullptr);
  void remove_listener(int id);

  // Session life cycle (queued as control messages, never "busy").
  // begin: restores the scene state when given, resets the rules, publishes
  // the object clouds, sends "session_start". end: saves the scene state
  // (storage, optimistic version), prepares the next session, sends
  // "session_end" with score and completion code.
  void begin_session(SessionInfo info);
  // `reason` one of kSessionEndReasons (anything else is sent as "aborted").
  void end_session(std::string reason = "finished");

  // Sends `to` (only) where the session stands, for a connection that
  // joins a running session (a spectator, a participant's reconnect): a
  // `state` event, and the pending `label_requested` / current
  // `placement_target` of the task if there is one. Queued like a command.
  void send_current_state(TextSink to);

  // Camera subscription (also set by the select_camera command): render
  // `camera` at up to fps with JPEG quality; fps 0 unsubscribes.
  void subscribe(sim::CameraId camera, int fps, int quality);
  // Caps on every subscription's fps (1..30) and JPEG quality (10..95),
  // clamped: the participant connection's stream adaptation sets them
  // (live/stream_control.hpp); 30 and 95 = no cap. Thread-safe, takes
  // effect at the next render.
  void set_stream_caps(int fps, int quality);

  // Latest-wins slots. Thread-safe; never blocks on the worker.
  PublishedFrame latest_frame(sim::CameraId camera) const;
  PublishedFrame latest_clouds() const;

  WorkerSnapshot snapshot() const;
  // Timings of the response frames since the last call (at most the last
  // 4096; benchmarks split the command -> frame latency with them).
  std::vector<ResponseTiming> take_response_timings();
  // Blocks until every command and control message submitted before the
  // call was handled (tests, shutdown).
  void drain();
  void stop();

 private:
  struct Impl;
  explicit EnvironmentWorker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace grasplab::live
