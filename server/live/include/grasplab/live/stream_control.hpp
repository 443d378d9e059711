// StreamController: adapts one participant's camera stream (JPEG quality and
// frame rate) to what their connection actually delivers, and keeps the
// object-cloud frames inside the same acknowledgement window and a bounded
// share of the link. Pure logic: every input carries its own time (ms, any
// monotonic origin), nothing reads a clock, so tests feed synthetic samples
// and get deterministic decisions.
//
// Measurements (per connection):
//   - a frame handed to the socket (on_sent / on_cloud_sent: its key,
//     bytes, time);
//   - the client's `frame_ack` of it (on_acked): delivery delay = ack time -
//     send time (one-way transmission + queueing + the ack's way back);
//     acknowledged bytes over time = the throughput the path achieved;
//     the bottleneck rate = the median of "back-to-back" samples (frames
//     each sent while the one acknowledged before it was still on its way,
//     kRunFrames in a row: their bytes over the time between the acks),
//     whatever the bottleneck is (the link, or a client too busy to read);
//     a sample whose frames were sent no faster than their acks came back
//     is app-limited (the renderer, not the link, set the pace): it may
//     raise the estimate, never lower it;
//   - without acks (an old client): the completed socket write (on_written)
//     stands in for the ack; kernel buffers then hide part of the queue.
// Flow control (ack mode): at most window() frames are unacknowledged, an
// object-cloud frame counting as one of them, so a slow link queues a
// bounded number of frames, never seconds of them; newer frames replace
// waiting ones (latest-wins upstream, one slot per camera and one for the
// clouds, so the two never displace each other). A cloud frame goes only
// when no camera frame is unacknowledged (camera frames first: they answer
// commands), at most one at a time, at most kCloudShare of the bottleneck
// rate on average, and no larger than cloud_byte_cap() (the sender thins it).
//
// Decisions, every kPeriodMs of traffic, in this priority:
//   1. command -> frame latency: the window bounds the queue; congestion =
//      delay above the path's base delay by more than queue_target_ms, or
//      frames skipped because the window was full.
//   2. frame rate: under congestion quality goes down first (to
//      min_quality) so the frame rate holds; only then the frame rate (to
//      what the bottleneck carries, never below min_fps).
//   3. quality: with headroom the frame rate comes back first (to max_fps),
//      then quality (to max_quality), never above a recently measured
//      capacity.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string_view>
#include <utility>

#include "grasplab/core/result.hpp"

namespace grasplab::live {

// The limits a researcher sets (per study, docs/api.md "Stream limits";
// the server's --stream-fps / --stream-quality otherwise) and the
// controller's targets.
struct StreamLimits {
  int min_fps = 10, max_fps = 30;          // 1..30, min <= max
  int min_quality = 20, max_quality = 75;  // JPEG quality 10..95, min <= max
  double queue_target_ms = 80;             // queueing delay tolerated, 10..1000 ms
};
// invalid_argument naming the field when a limit is out of range.
Status validate(const StreamLimits& limits);

// A study's own limits (docs/api.md "Stream limits"); unset = the server's.
struct StudyStreamLimits {
  std::optional<int> min_fps, max_fps;          // 1..30
  std::optional<int> min_quality, max_quality;  // 10..95
};
// The server's limits with the study's set ones in their place. A study
// end that crosses the server's other end of the same range takes it along
// (a study max_fps of 5 under a server min_fps of 10 gives 5..5); values
// are clamped to the ranges above.
StreamLimits within_study(const StreamLimits& server, const StudyStreamLimits& study);

// Connection grade shown to the participant and the researcher.
enum class StreamGrade { kGood, kFair, kPoor };
std::string_view to_string(StreamGrade g);  // "good" | "fair" | "poor"

struct StreamStats {
  double delivered_fps = 0;  // acknowledged (or written) camera frames per second, smoothed
  double bitrate_kbps = 0;   // acknowledged camera and cloud bytes, kbit/s (1000 bit), smoothed
  double link_kbps = 0;      // bottleneck rate estimate, kbit/s (0 = not measured yet)
  double delay_ms = 0;       // mean delivery delay of the last period (ms)
  double base_delay_ms = 0;  // lowest delivery delay of the last ~10 s (ms)
  int target_fps = 0;        // what the renderer is asked for (within the limits)
  int quality = 0;           // JPEG quality the renderer is asked for
  int window = 0;            // frames allowed unacknowledged
  bool acks = false;         // the client acknowledges frames
  StreamGrade grade = StreamGrade::kGood;
};

class StreamController {
 public:
  static constexpr double kPeriodMs = 500;       // decision period
  static constexpr double kAckTimeoutMs = 2000;  // an unacked frame stops counting after this
  static constexpr std::size_t kMaxInFlight = 8;
  static constexpr double kCloudShare = 0.25;  // of the bottleneck rate, on average
  static constexpr double kCloudLinkMs = 150;  // a cloud frame: at most this much link time
  static constexpr std::size_t kMinCloudCap = 16 * 1024;  // bytes; cloud_byte_cap() floor
  static constexpr std::size_t kRunFrames = 4;            // back-to-back frames per sample
  static constexpr std::size_t kRateSamples = 16;         // back-to-back samples kept
  static constexpr std::size_t kMinRateSamples = 4;       // before the median counts

  explicit StreamController(StreamLimits limits);

  // A camera frame handed to the socket at t_ms. `key` identifies it in the
  // client's ack (camera << 32 | sequence); `sequence_gap` = frames of the
  // same camera the renderer published since the previous one sent (0 = none
  // skipped).
  void on_sent(std::uint64_t key, std::size_t bytes, std::uint32_t sequence_gap, double t_ms);
  // An object-cloud frame handed to the socket at t_ms (key: cloud_key).
  void on_cloud_sent(std::uint64_t key, std::size_t bytes, double t_ms);
  // The client acknowledged `key` (camera_key or cloud_key) at t_ms.
  // Unknown keys are ignored (returns false): a stale ack, or one after a
  // camera switch.
  bool on_acked(std::uint64_t key, double t_ms);
  // A camera frame's socket write completed at t_ms (used only while the
  // client has never acknowledged a frame).
  void on_written(std::size_t bytes, double t_ms);
  // May another camera frame go out at t_ms (ack mode: fewer than window()
  // unacknowledged; frames unacked for kAckTimeoutMs are dropped first)?
  bool may_send(double t_ms);
  // May an object-cloud frame go out at t_ms (always without acks; in ack
  // mode: no camera frame and no other cloud frame unacknowledged, a free
  // window slot, and the cloud share of the bottleneck rate spent)?
  bool may_send_cloud(double t_ms);
  // The largest cloud frame worth sending (bytes): kCloudLinkMs of the
  // bottleneck rate, at least kMinCloudCap; 0 = no limit (rate unknown, or
  // no acks).
  std::size_t cloud_byte_cap() const;
  // Closes a decision period when kPeriodMs passed since the last one.
  // Returns true when target_fps or quality changed.
  bool update(double t_ms);

  static std::uint64_t camera_key(int camera, std::uint32_t seq) {
    return (static_cast<std::uint64_t>(camera) << 32) | seq;
  }
  static std::uint64_t cloud_key(std::uint32_t seq) { return (std::uint64_t{1} << 40) | seq; }

  int target_fps() const { return fps_; }
  int quality() const { return quality_; }
  int window() const;
  const StreamLimits& limits() const { return limits_; }
  StreamStats stats() const;

 private:
  struct InFlight {
    std::uint64_t key;
    std::size_t bytes;
    double sent_ms;
    bool cloud;
    double last_ack_at_send;  // time of the newest ack when it was sent (-1: none)
  };
  void delivered(std::size_t bytes, double delay_ms);
  void rate_sample(double bytes_per_s, bool app_limited);
  double expiry_ms(const InFlight& f) const;  // unacknowledged for this long: lost
  void expire(double t_ms);
  int camera_in_flight() const;
  bool cloud_in_flight() const;
  void decide(double period_ms);

  StreamLimits limits_;
  int fps_, quality_;
  bool acks_ = false;
  std::deque<InFlight> in_flight_;
  std::deque<double> written_sent_ms_;  // no-ack mode: send times of frames being written
  double last_ack_ms_ = -1;             // the newest acknowledgement (any frame)
  struct RunAck {
    double ack_ms, bytes, sent_ms;
  };
  std::deque<RunAck> run_;           // back-to-back acks in a row
  int app_limited_samples_ = 0;      // rate samples paced by the sender (kept if higher)
  std::deque<double> rate_samples_;  // back-to-back delivery rates, bytes/s, newest last
  double link_rate_ = 0;             // their median, bytes/s (0 = none yet)
  double next_cloud_ms_ = 0;         // the cloud share allows the next cloud frame from then
  double period_start_ = -1;
  // this period
  int period_frames_ = 0, period_sent_ = 0, period_skipped_ = 0;
  double period_bytes_ = 0, period_delay_sum_ = 0, period_min_delay_ = 0;
  double period_cloud_bytes_ = 0;
  // smoothed figures
  double fps_ewma_ = 0, bytes_per_s_ewma_ = 0, frame_bytes_ewma_ = 0, delay_ms_ = 0;
  std::deque<double> period_min_delays_;  // min delay of each of the last periods with frames
  double capacity_bytes_per_s_ = 0;       // measured when congested (0 = unknown)
  int periods_since_congestion_ = 1000;
  bool congested_ = false;
};

}  // namespace grasplab::live
