#include "grasplab/live/stream_control.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace grasplab::live {

namespace {
constexpr std::size_t kBaseDelayPeriods = 20;  // ~10 s of active periods
constexpr int kForgetCapacityPeriods = 20;     // probe above the old capacity after ~10 s
constexpr double kBudgetShare = 0.85;          // of the capacity, when congested
constexpr double kHeadroomShare = 0.8;         // a raise must fit in this share of capacity
constexpr double kQualityStepBytes = 1.1;      // +5 quality ~ +10 % bytes per frame (q 30..80)
constexpr double kEwma = 0.5;                  // weight of the newest period
constexpr double kMaxPeriodMs = 3000;          // a slow link's period grows to this
constexpr double kWindowRttCapMs = 200;        // the window fills at most this much path
constexpr double kMaxDelayMs = 250;            // delivery delay above this is congestion
// a run of frames sent over at least this share of the time their acks took
// was paced by the sender, not the link
constexpr double kAppLimitedShare = 0.8;
}  // namespace

Status validate(const StreamLimits& l) {
  auto bad = [](const std::string& field, const std::string& range) -> Status {
    return make_error("invalid_argument", field + " must be " + range, field);
  };
  if (l.min_fps < 1 || l.min_fps > 30) return bad("min_fps", "1..30");
  if (l.max_fps < l.min_fps || l.max_fps > 30) return bad("max_fps", "min_fps..30");
  if (l.min_quality < 10 || l.min_quality > 95) return bad("min_quality", "10..95");
  if (l.max_quality < l.min_quality || l.max_quality > 95)
    return bad("max_quality", "min_quality..95");
  if (!(l.queue_target_ms >= 10 && l.queue_target_ms <= 1000))
    return bad("queue_target_ms", "10..1000");
  return ok_status();
}

StreamLimits within_study(const StreamLimits& server, const StudyStreamLimits& study) {
  StreamLimits l = server;
  auto range = [](int& lo, int& hi, const std::optional<int>& slo, const std::optional<int>& shi,
                  int min, int max) {
    if (slo) lo = std::clamp(*slo, min, max);
    if (shi) hi = std::clamp(*shi, min, max);
    if (lo > hi) {
      // the end the study set wins; the other follows it
      if (shi && !slo)
        lo = hi;
      else
        hi = lo;
    }
  };
  range(l.min_fps, l.max_fps, study.min_fps, study.max_fps, 1, 30);
  range(l.min_quality, l.max_quality, study.min_quality, study.max_quality, 10, 95);
  return l;
}

std::string_view to_string(StreamGrade g) {
  switch (g) {
    case StreamGrade::kGood:
      return "good";
    case StreamGrade::kFair:
      return "fair";
    case StreamGrade::kPoor:
      return "poor";
  }
  return "fair";
}

StreamController::StreamController(StreamLimits limits) : limits_(limits) {
  fps_ = limits_.max_fps;
  // start in the middle of the quality range (on a multiple of 5): a fast
  // link climbs to the maximum in a few periods, a slow one starts lower
  const int mid = (limits_.min_quality + limits_.max_quality) / 2;
  quality_ = std::clamp(mid - mid % 5, limits_.min_quality, limits_.max_quality);
}

int StreamController::window() const {
  if (!acks_) return 1;
  // enough frames to fill the path at the target rate (base delay = one
  // frame's transmission plus the round trip), plus one
  const double base = period_min_delays_.empty()
                          ? 0.0
                          : *std::min_element(period_min_delays_.begin(), period_min_delays_.end());
  const int w = static_cast<int>(std::ceil(fps_ * std::min(base, kWindowRttCapMs) / 1000.0)) + 1;
  return std::clamp(w, 2, static_cast<int>(kMaxInFlight));
}

void StreamController::on_sent(std::uint64_t key, std::size_t bytes, std::uint32_t sequence_gap,
                               double t_ms) {
  if (period_start_ < 0) period_start_ = t_ms;
  ++period_sent_;
  period_skipped_ += static_cast<int>(std::min<std::uint32_t>(sequence_gap, 1000));
  in_flight_.push_back({key, bytes, t_ms, false, last_ack_ms_});
  while (in_flight_.size() > kMaxInFlight * 2) in_flight_.pop_front();
  written_sent_ms_.push_back(t_ms);
  while (written_sent_ms_.size() > kMaxInFlight * 2) written_sent_ms_.pop_front();
}

void StreamController::on_cloud_sent(std::uint64_t key, std::size_t bytes, double t_ms) {
  if (period_start_ < 0) period_start_ = t_ms;
  in_flight_.push_back({key, bytes, t_ms, true, last_ack_ms_});
  while (in_flight_.size() > kMaxInFlight * 2) in_flight_.pop_front();
  // the clouds' share of the link: this frame's bytes, spread over time
  next_cloud_ms_ = link_rate_ > 0
                       ? t_ms + 1000.0 * static_cast<double>(bytes) / (kCloudShare * link_rate_)
                       : t_ms;
}

bool StreamController::on_acked(std::uint64_t key, double t_ms) {
  auto it = std::find_if(in_flight_.begin(), in_flight_.end(),
                         [key](const InFlight& f) { return f.key == key; });
  if (it == in_flight_.end()) return false;
  acks_ = true;
  written_sent_ms_.clear();
  const double delay = std::max(0.0, t_ms - it->sent_ms);
  // back-to-back: this frame left while the previous acknowledged one was
  // still on its way (it reached the bottleneck before that one had left
  // it: sent at least a base delay before that ack), so the time between
  // the two acks is what the bottleneck took for this frame's bytes. A
  // sample spans kRunFrames such frames in a row: a client that read late
  // and acknowledged two frames at once would otherwise count as a link
  // many times faster than it is.
  double base = period_min_delays_.empty()
                    ? -1.0
                    : *std::min_element(period_min_delays_.begin(), period_min_delays_.end());
  if (period_frames_ > 0 && (base < 0 || period_min_delay_ < base)) base = period_min_delay_;
  const bool back_to_back = base >= 0 && last_ack_ms_ >= 0 && it->sent_ms + base <= last_ack_ms_;
  if (!back_to_back) run_.clear();
  if (run_.empty())
    run_.push_back({t_ms, 0.0, it->sent_ms});  // a run starts at this ack
  else
    run_.push_back({t_ms, static_cast<double>(it->bytes), it->sent_ms});
  while (run_.size() > kRunFrames + 1) run_.pop_front();
  if (run_.size() == kRunFrames + 1 && t_ms - run_.front().ack_ms >= 1.0) {
    double bytes = 0;
    for (std::size_t i = 1; i < run_.size(); ++i) bytes += run_[i].bytes;
    const double ack_span = t_ms - run_.front().ack_ms;
    const double send_span = it->sent_ms - run_.front().sent_ms;
    // App-limited: the frames left no faster than the acks came back, so
    // the acks only mirror the renderer's pace (a link faster than what is
    // sent looks exactly as fast as what is sent). Such a sample may raise
    // the estimate, never lower it: otherwise a stream held at a low frame
    // rate measures its own rate as the link's and never climbs back (seen:
    // a 2 Mbit/s link estimated at 1.2 Mbit/s, the frame rate stuck at 10).
    const bool app_limited = send_span >= kAppLimitedShare * ack_span;
    rate_sample(1000.0 * bytes / ack_span, app_limited);
  }
  last_ack_ms_ = t_ms;
  if (it->cloud)
    period_cloud_bytes_ += static_cast<double>(it->bytes);
  else
    delivered(it->bytes, delay);
  // frames sent before it and never acknowledged were lost to the client
  // (a reconnect, a camera switch): they stop counting against the window
  in_flight_.erase(in_flight_.begin(), it + 1);
  return true;
}

void StreamController::rate_sample(double bytes_per_s, bool app_limited) {
  if (app_limited) {
    ++app_limited_samples_;
    if (bytes_per_s <= link_rate_) return;
  }
  rate_samples_.push_back(bytes_per_s);
  while (rate_samples_.size() > kRateSamples) rate_samples_.pop_front();
  if (rate_samples_.size() < kMinRateSamples) return;
  std::vector<double> v(rate_samples_.begin(), rate_samples_.end());
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  link_rate_ = v[v.size() / 2];
}

void StreamController::on_written(std::size_t bytes, double t_ms) {
  if (acks_ || written_sent_ms_.empty()) return;
  const double sent = written_sent_ms_.front();
  written_sent_ms_.pop_front();
  // in_flight_ stays: the client's first ack (written comes before it)
  // must still find its frame
  delivered(bytes, std::max(0.0, t_ms - sent));
}

void StreamController::delivered(std::size_t bytes, double delay_ms) {
  const bool first = period_frames_ == 0;
  ++period_frames_;
  period_bytes_ += static_cast<double>(bytes);
  period_delay_sum_ += delay_ms;
  if (first || delay_ms < period_min_delay_) period_min_delay_ = delay_ms;
}

double StreamController::expiry_ms(const InFlight& f) const {
  // a large frame on a slow link takes its time: twice its transmission on top
  const double transmission =
      link_rate_ > 0 ? 1000.0 * static_cast<double>(f.bytes) / link_rate_ : 0.0;
  return kAckTimeoutMs + 2 * transmission;
}

void StreamController::expire(double t_ms) {
  while (!in_flight_.empty() && t_ms - in_flight_.front().sent_ms > expiry_ms(in_flight_.front()))
    in_flight_.pop_front();
}

int StreamController::camera_in_flight() const {
  return static_cast<int>(std::count_if(in_flight_.begin(), in_flight_.end(),
                                        [](const InFlight& f) { return !f.cloud; }));
}

bool StreamController::cloud_in_flight() const {
  return std::any_of(in_flight_.begin(), in_flight_.end(),
                     [](const InFlight& f) { return f.cloud; });
}

bool StreamController::may_send(double t_ms) {
  if (!acks_) return true;
  expire(t_ms);
  // a cloud frame in flight takes one slot of the window
  return static_cast<int>(in_flight_.size()) < window();
}

bool StreamController::may_send_cloud(double t_ms) {
  if (!acks_) return true;
  expire(t_ms);
  if (camera_in_flight() > 0 || cloud_in_flight()) return false;
  if (static_cast<int>(in_flight_.size()) >= window()) return false;
  return t_ms >= next_cloud_ms_;
}

std::size_t StreamController::cloud_byte_cap() const {
  if (!acks_ || link_rate_ <= 0) return 0;
  return std::max(kMinCloudCap, static_cast<std::size_t>(link_rate_ * kCloudLinkMs / 1000.0));
}

bool StreamController::update(double t_ms) {
  if (period_start_ < 0) {
    period_start_ = t_ms;
    return false;
  }
  const double period = t_ms - period_start_;
  if (period < kPeriodMs) return false;
  // a slow link delivers few frames per period: gather at least two
  // (or frames went out and none arrived for kMaxPeriodMs)
  if (period_frames_ < 2 && period_sent_ > 0 && period < kMaxPeriodMs) return false;
  const int fps_before = fps_, quality_before = quality_;
  decide(period);
  period_start_ = t_ms;
  period_frames_ = period_sent_ = period_skipped_ = 0;
  period_bytes_ = period_delay_sum_ = period_cloud_bytes_ = 0;
  return fps_ != fps_before || quality_ != quality_before;
}

void StreamController::decide(double period_ms) {
  if (period_frames_ < 2) {
    // a still scene renders nothing: no evidence either way; but frames
    // sent and (almost) none delivered for kMaxPeriodMs: the link is far
    // too slow for what is sent
    if (period_sent_ >= 2) {
      congested_ = true;
      periods_since_congestion_ = 0;
      if (quality_ > limits_.min_quality)
        quality_ = std::max(limits_.min_quality, quality_ - 20);
      else
        fps_ = std::max(limits_.min_fps, fps_ / 2);
    }
    return;
  }
  const double fps_now = period_frames_ * 1000.0 / period_ms;
  // camera and cloud bytes: what the path carried
  const double bytes_per_s = (period_bytes_ + period_cloud_bytes_) * 1000.0 / period_ms;
  const double frame_bytes = period_bytes_ / period_frames_;
  fps_ewma_ = fps_ewma_ == 0 ? fps_now : kEwma * fps_now + (1 - kEwma) * fps_ewma_;
  bytes_per_s_ewma_ =
      bytes_per_s_ewma_ == 0 ? bytes_per_s : kEwma * bytes_per_s + (1 - kEwma) * bytes_per_s_ewma_;
  frame_bytes_ewma_ =
      frame_bytes_ewma_ == 0 ? frame_bytes : kEwma * frame_bytes + (1 - kEwma) * frame_bytes_ewma_;
  delay_ms_ = period_delay_sum_ / period_frames_;
  period_min_delays_.push_back(period_min_delay_);
  while (period_min_delays_.size() > kBaseDelayPeriods) period_min_delays_.pop_front();
  const double base = *std::min_element(period_min_delays_.begin(), period_min_delays_.end());

  // 1. latency: a queue builds (delay above the base), or the link could
  // not take the frames the renderer made (skipped while the window or the
  // writer was full)
  const bool queueing = delay_ms_ - base > limits_.queue_target_ms || delay_ms_ > kMaxDelayMs;
  const int offered = period_sent_ + period_skipped_;
  const bool skipping = offered > 0 && period_skipped_ * 5 > offered;  // over 20 % skipped
  congested_ = queueing || skipping;

  if (congested_) {
    periods_since_congestion_ = 0;
    // what the bottleneck carries: its measured rate (back-to-back
    // samples), else what the path carried while it was congested
    if (link_rate_ > 0)
      capacity_bytes_per_s_ = link_rate_;
    else
      capacity_bytes_per_s_ = capacity_bytes_per_s_ == 0
                                  ? bytes_per_s
                                  : kEwma * bytes_per_s + (1 - kEwma) * capacity_bytes_per_s_;
    const double affordable_fps = kBudgetShare * capacity_bytes_per_s_ / frame_bytes;
    if (quality_ > limits_.min_quality) {
      // 2. frame rate before quality: smaller frames first
      const double ratio = affordable_fps / fps_;
      const int step = ratio < 0.5 ? 20 : ratio < 0.8 ? 10 : 5;
      quality_ = std::max(limits_.min_quality, quality_ - step);
    } else {
      // to what fits; with the bottleneck rate measured, a frame rate that
      // fits stays (the window holds the queue); without it, one less each
      // congested period
      const int fit = static_cast<int>(std::floor(affordable_fps));
      const int next = link_rate_ > 0 ? std::min(fit, fps_) : std::min(fit, fps_ - 1);
      fps_ = std::clamp(next, limits_.min_fps, limits_.max_fps);
    }
    return;
  }

  // 3. headroom: frame rate back first, then quality, within the capacity
  // measured the last time the link was the bottleneck
  if (++periods_since_congestion_ > kForgetCapacityPeriods) capacity_bytes_per_s_ = 0;
  if (link_rate_ > 0 && capacity_bytes_per_s_ > 0)
    capacity_bytes_per_s_ = std::max(capacity_bytes_per_s_, link_rate_);
  auto fits = [&](double needed_bytes_per_s) {
    return capacity_bytes_per_s_ == 0 ||
           needed_bytes_per_s < kHeadroomShare * capacity_bytes_per_s_;
  };
  if (fps_ < limits_.max_fps) {
    const int next = std::min(limits_.max_fps, fps_ + std::max(1, fps_ / 4));
    if (fits(next * frame_bytes_ewma_)) fps_ = next;
  } else if (quality_ < limits_.max_quality) {
    if (fits(fps_ * frame_bytes_ewma_ * kQualityStepBytes))
      quality_ = std::min(limits_.max_quality, quality_ + 5);
  }
}

StreamStats StreamController::stats() const {
  StreamStats s;
  s.delivered_fps = fps_ewma_;
  s.bitrate_kbps = bytes_per_s_ewma_ * 8 / 1000;
  s.link_kbps = link_rate_ * 8 / 1000;
  s.delay_ms = delay_ms_;
  s.base_delay_ms = period_min_delays_.empty()
                        ? 0.0
                        : *std::min_element(period_min_delays_.begin(), period_min_delays_.end());
  s.target_fps = fps_;
  s.quality = quality_;
  s.window = window();
  s.acks = acks_;
  const int mid = (limits_.min_quality + limits_.max_quality) / 2;
  if (delay_ms_ > 400 || (congested_ && fps_ewma_ < limits_.min_fps))
    s.grade = StreamGrade::kPoor;
  else if (!congested_ && fps_ == limits_.max_fps && quality_ >= mid && delay_ms_ < 250)
    s.grade = StreamGrade::kGood;
  else
    s.grade = StreamGrade::kFair;
  return s;
}

}  // namespace grasplab::live
