// The grasplab.v1 WebSocket protocol, text part (docs/protocol.md): JSON
// commands from the browser or a bot, replies and server events. Strict:
// every field is known, typed, finite and inside its range, or the command
// is answered with an error naming the operation, the request id and the
// field. Transport-independent (takes and returns strings).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/sim/environment.hpp"

namespace grasplab::live {

inline constexpr std::string_view kProtocolVersion = "grasplab.v1";
inline constexpr std::size_t kMaxTextMessage = 16 * 1024;             // bytes per text message
inline constexpr std::int64_t kMaxRequestId = 9'007'199'254'740'991;  // 2^53 - 1
inline constexpr int kMaxHeadSteps = 5;  // |pan_steps|, |tilt_steps| per command
inline constexpr int kMinFps = 1, kMaxFps = 30;
inline constexpr int kMinQuality = 10, kMaxQuality = 95;
inline constexpr std::size_t kMaxLabelChars = 64;

// Every code an error reply can carry (docs/protocol.md §2, whose table a
// test compares with this list). error_message() sends any other code as
// "internal", so a client never sees a code the document does not list.
inline constexpr std::array<std::string_view, 15> kErrorCodes = {
    "bad_json",      "too_large",    "wrong_type", "unknown_type",     "unknown_field",
    "missing_field", "out_of_range", "not_finite", "invalid_argument", "invalid_state",
    "rate_limited",  "busy",         "read_only",  "stopped",          "internal"};
// Every reason a session_end event can carry (docs/protocol.md §3).
//   slot_ended: the slot or the session length is over; finished: ended
//   early as completed (the participant finished, or a researcher ended
//   it); aborted: a researcher aborted it; replaced: another session was
//   bound to the environment; server_stopped: the server shut down.
inline constexpr std::array<std::string_view, 5> kSessionEndReasons = {
    "slot_ended", "finished", "aborted", "replaced", "server_stopped"};
bool is_error_code(std::string_view code);
bool is_session_end_reason(std::string_view reason);

enum class CommandType {
  kSetGripperTarget,
  kGripper,
  kHead,
  kSelectCamera,
  kLabel,
  kInstructions,
  kHeartbeat,
  // {"type":"frame_ack","id","camera","seq"}: the client received a camera
  // frame; {"type":"frame_ack","id","kind":"clouds","seq"}: an object-cloud
  // frame (docs/protocol.md §1). Answered by the connection, never queued,
  // no reply when accepted; feeds the stream adaptation (stream_control.hpp).
  kFrameAck,
};
std::string_view to_string(CommandType t);  // the "type" token

// A validated command. Only the members of its type are meaningful.
struct Command {
  CommandType type = CommandType::kHeartbeat;
  std::int64_t id = 0;                // client request id, 0..2^53-1
  sim::Arm arm = sim::Arm::kRight;    // set_gripper_target, gripper
  Pose target;                        // set_gripper_target: tool frame, base_link, metres
  bool close = false;                 // gripper: action "close" (true) / "open"
  int pan_steps = 0, tilt_steps = 0;  // head: -5..5 each (positive pan = left, tilt = down)
  sim::CameraId camera = sim::CameraId::kHead;  // select_camera
  int fps = 15;                                 // select_camera: 1..30
  int quality = 75;                             // select_camera: JPEG quality 10..95
  std::string text;                             // label: 1..64 printable characters (UTF-8 allowed)
  bool visible = false;                         // instructions
  std::uint32_t seq = 0;                        // frame_ack: frame sequence 1..2^32-1
  bool clouds = false;                          // frame_ack: of an object-cloud frame
};

// A rejected message: becomes {"type":"error", "op", "id", "code",
// "message", "field"}; op/id are empty/null when they could not be read.
struct ProtocolError {
  std::string op;
  std::optional<std::int64_t> id;
  Error error;  // code: bad_json, too_large, unknown_type, unknown_field,
                // missing_field, wrong_type, not_finite, out_of_range,
                // rate_limited, busy, read_only, invalid_state, ...
};

struct ParsedCommand {
  std::optional<Command> command;  // set on success
  ProtocolError error;             // meaningful when !command
};

// Parses one text message (<= kMaxTextMessage bytes).
ParsedCommand parse_command(std::string_view text);

// ---- outbound text messages ------------------------------------------------
// {"type":"ack","op":..,"id":..,  ...extra fields}
std::string ack_message(std::string_view op, std::int64_t id,
                        const nlohmann::json& extra = nlohmann::json::object());
std::string error_message(const ProtocolError& e);
// {"type":<type>, "t_ms":<server time>, ...body}
std::string event_message(std::string_view type, std::int64_t t_ms,
                          const nlohmann::json& body = nlohmann::json::object());
// Error helper: an error for command c.
ProtocolError command_error(const Command& c, Error e);

// Token bucket for commands of one connection: `rate` per second, up to
// `burst` at once. Not thread-safe (one per connection strand).
class RateLimiter {
 public:
  explicit RateLimiter(double rate = 60.0, double burst = 120.0);
  // True when a command may pass at now_ms (consumes one token).
  bool allow(std::int64_t now_ms);

 private:
  double rate_, burst_, tokens_;
  std::int64_t last_ms_ = -1;
};

}  // namespace grasplab::live
