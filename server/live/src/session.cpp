#include "grasplab/live/session.hpp"

namespace grasplab::live {

Session::Session(EnvironmentWorker& worker, SessionOptions options, TextSink out,
                 FrameNotify frames)
    : worker_(worker),
      options_(options),
      clock_(options.clock ? options.clock : &system_clock_),
      out_(std::move(out)),
      limiter_(options.command_rate, options.command_burst),
      ack_limiter_(kFrameAckRate, kFrameAckBurst) {
  listener_ = worker_.add_listener(
      [this](const std::string& msg) {
        // cheap check before the sink sees it
        if (msg.find("\"type\":\"session_end\"") != std::string::npos) ended_ = true;
        if (out_) out_(msg);
      },
      std::move(frames));
}

Session::~Session() {
  worker_.remove_listener(listener_);
}

std::vector<std::string> Session::handle_text(std::string_view text) {
  std::vector<std::string> out;
  ParsedCommand parsed = parse_command(text);
  if (!parsed.command) {
    out.push_back(error_message(parsed.error));
    return out;
  }
  const Command& c = *parsed.command;
  if (c.type == CommandType::kFrameAck) {
    // answered here, apart from the command bucket: a client acking every
    // frame at 30 fps keeps its whole command budget
    const std::int64_t now = clock_->now_ms();
    if (!ack_limiter_.allow(now)) {
      out.push_back(error_message(command_error(
          c, make_error("rate_limited",
                        "too many frame_acks: at most " +
                            std::to_string(static_cast<int>(kFrameAckRate)) + " per second",
                        "type"))));
      return out;
    }
    if (frame_acks_.size() >= kMaxPendingFrameAcks) frame_acks_.erase(frame_acks_.begin());
    frame_acks_.push_back({c.camera, c.seq, c.clouds, now});
    return out;
  }
  if (!limiter_.allow(clock_->now_ms())) {
    out.push_back(error_message(command_error(
        c, make_error("rate_limited",
                      "too many commands: at most " + std::to_string(options_.command_rate) +
                          " per second (burst " + std::to_string(options_.command_burst) + ")",
                      "type"))));
    return out;
  }
  if (options_.role == SessionRole::kSpectator) {
    // spectators watch: they may choose which camera slot to read and
    // send heartbeats; everything else is read-only
    if (c.type == CommandType::kSelectCamera) {
      camera_ = c.camera;
      out.push_back(ack_message(to_string(c.type), c.id,
                                {{"camera", std::string(sim::to_string(c.camera))}}));
      return out;
    }
    if (c.type != CommandType::kHeartbeat) {
      out.push_back(error_message(command_error(
          c, make_error("read_only", "spectators cannot control the robot", "type"))));
      return out;
    }
  }
  // heartbeats are answered here from the worker's snapshot: never queued
  // behind commands, never "busy" (docs/protocol.md §1)
  if (c.type == CommandType::kHeartbeat) {
    out.push_back(worker_.heartbeat_ack(c.id));
    return out;
  }
  if (c.type == CommandType::kSelectCamera) camera_ = c.camera;
  TextSink sink = out_;
  Status st = worker_.submit(c, [sink](const std::string& reply) {
    if (sink) sink(reply);
  });
  if (!st) out.push_back(error_message(command_error(c, st.error())));
  return out;
}

std::vector<Session::FrameAck> Session::take_frame_acks() {
  std::vector<FrameAck> out;
  out.swap(frame_acks_);
  return out;
}

PublishedFrame Session::next_camera_frame(std::uint32_t seen) const {
  PublishedFrame f = worker_.latest_frame(camera_.load());
  if (f.sequence == seen) f.bytes.reset();
  return f;
}

PublishedFrame Session::next_clouds(std::uint32_t seen) const {
  PublishedFrame f = worker_.latest_clouds();
  if (f.sequence == seen) f.bytes.reset();
  return f;
}

}  // namespace grasplab::live
