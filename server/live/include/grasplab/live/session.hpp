// Session: one WebSocket connection's view of an environment worker, for a
// participant (drives the robot) or a spectator (researcher watching
// read-only). Transport-independent: the connection feeds text messages to
// handle_text() on its strand and writes what comes back; asynchronous
// replies and events arrive through the sink (on the worker thread: post
// them to the strand, never block); frames are pulled latest-wins with
// next_camera_frame() / next_clouds() when the frame notification fires.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/clock.hpp"
#include "grasplab/live/environment_worker.hpp"
#include "grasplab/live/protocol.hpp"

namespace grasplab::live {

enum class SessionRole { kParticipant, kSpectator };

struct SessionOptions {
  SessionRole role = SessionRole::kParticipant;
  double command_rate = 60.0;    // commands per second (token bucket)
  double command_burst = 120.0;  // bucket size
  const Clock* clock = nullptr;  // rate limiting; null = system clock
};

class Session {
 public:
  using TextSink = EnvironmentWorker::TextSink;
  using FrameNotify = EnvironmentWorker::FrameNotify;

  // The worker must outlive the session. `out` receives acks/errors of
  // accepted commands and every event of the environment's session.
  Session(EnvironmentWorker& worker, SessionOptions options, TextSink out,
          FrameNotify frames = nullptr);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  // One text message from the client. Returns the replies to send at once
  // (parse errors, "rate_limited", "busy", "read_only", local acks); the
  // reply of a command handed to the worker comes later through `out`.
  std::vector<std::string> handle_text(std::string_view text);

  // Newest frame of the selected camera / newest object clouds when their
  // sequence differs from `seen` (else bytes is null).
  PublishedFrame next_camera_frame(std::uint32_t seen) const;
  PublishedFrame next_clouds(std::uint32_t seen) const;
  sim::CameraId camera() const { return camera_.load(); }

  // The frame_acks accepted since the last call, oldest first (at most
  // kMaxPendingFrameAcks; older ones are dropped). frame_ack has its own
  // token bucket (kFrameAckRate per second, burst kFrameAckBurst) and no
  // reply when accepted; it does not count as activity.
  struct FrameAck {
    sim::CameraId camera = sim::CameraId::kHead;
    std::uint32_t seq = 0;
    bool clouds = false;     // an object-cloud frame (camera unused)
    std::int64_t at_ms = 0;  // when it arrived (the session's clock)
  };
  static constexpr std::size_t kMaxPendingFrameAcks = 64;
  static constexpr double kFrameAckRate = 64, kFrameAckBurst = 128;
  std::vector<FrameAck> take_frame_acks();

  // True once a session_end event went through this session.
  bool ended() const { return ended_.load(); }
  SessionRole role() const { return options_.role; }

 private:
  EnvironmentWorker& worker_;
  SessionOptions options_;
  SystemClock system_clock_;
  const Clock* clock_;
  TextSink out_;
  RateLimiter limiter_;
  RateLimiter ack_limiter_;
  std::vector<FrameAck> frame_acks_;
  int listener_ = 0;
  std::atomic<sim::CameraId> camera_{sim::CameraId::kHead};
  std::atomic<bool> ended_{false};
};

}  // namespace grasplab::live
