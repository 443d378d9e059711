// StreamController: the stream adaptation, fed by a deterministic link
// simulation (1 ms steps, simulated time only): a renderer publishing
// latest-wins frames at the controller's rate and quality, a bottleneck of
// fixed capacity with a FIFO queue, a fixed round trip, and the client's
// frame_ack on arrival. No wall clock anywhere.
#include "grasplab/live/stream_control.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

namespace grasplab::live {
namespace {

// JPEG bytes per frame at a quality: ~30 KB at q75, ~12 KB at q30 (the head
// camera's 640x480 frames are of this order).
std::size_t frame_bytes(int quality) {
  return static_cast<std::size_t>(400 * quality);
}

struct LinkRun {
  double delivered_fps = 0;  // frames acknowledged per second, last `measure_s`
  double mean_delay_ms = 0;  // publish -> arrival at the client, last `measure_s`
  double max_delay_ms = 0;
  int final_fps = 0, final_quality = 0;
  bool invariant_held = true;  // fps below max only with quality at min
  bool limits_held = true;
  // object-cloud frames (set_clouds), last `measure_s`
  int clouds_delivered = 0;
  double cloud_bytes_per_s = 0;
  std::size_t largest_cloud_sent = 0;  // bytes, whole run
  double max_motion_delay_ms = 0;      // camera frames published while moving
};

class LinkSim {
 public:
  LinkSim(StreamController& c, double capacity_bytes_per_s, double rtt_ms, bool acks = true)
      : c_(c), capacity_(capacity_bytes_per_s), rtt_(rtt_ms), acks_(acks) {}

  void set_capacity(double bytes_per_s) { capacity_ = bytes_per_s; }
  // JPEG bytes per quality unit (frame_bytes: 400; real head frames of a
  // busy scene are larger)
  void set_bytes_per_quality(std::size_t b) { bytes_per_quality_ = b; }
  // The scene moves for `moving_ms`, then rests for `still_ms`, and so on
  // (the renderer publishes nothing at rest); a cloud frame of
  // `cloud_bytes` is published `cloud_after_ms` into each rest, as the
  // worker's rest segmentation does. The writer sends camera frames first,
  // then clouds as the controller allows, thinned to its cap.
  void set_motion(double moving_ms, double still_ms) {
    moving_ms_ = moving_ms;
    still_ms_ = still_ms;
  }
  // The client reads (and acknowledges) only every `ms`: its acks come in
  // bunches 2 ms apart, as from a page whose main thread was busy.
  void set_ack_batches(double ms) { ack_batch_ms_ = ms; }
  void set_clouds(std::size_t cloud_bytes, double cloud_after_ms) {
    cloud_bytes_ = cloud_bytes;
    cloud_after_ms_ = cloud_after_ms;
  }

  // Runs `seconds`; figures are measured over the last `measure_s`.
  LinkRun run(double seconds, double measure_s) {
    LinkRun r;
    const double end = t_ + seconds * 1000, measure_from = end - measure_s * 1000;
    int delivered = 0;
    double delay_sum = 0, cloud_bytes = 0;
    for (; t_ < end; t_ += 1) {
      // renderer: a new frame every 1/fps while the scene moves (without
      // set_motion: all the time)
      const double cycle = moving_ms_ + still_ms_;
      const double phase = still_ms_ > 0 ? std::fmod(t_, cycle) : 0;
      const bool moving = phase < moving_ms_;
      if (moving && t_ >= next_render_) {
        slot_ = Frame{++seq_,
                      bytes_per_quality_ > 0
                          ? bytes_per_quality_ * static_cast<std::size_t>(c_.quality())
                          : frame_bytes(c_.quality()),
                      t_};
        next_render_ = t_ + 1000.0 / c_.target_fps();
      }
      // the rest segmentation's clouds, once per rest
      if (cloud_bytes_ > 0 && !moving && phase - moving_ms_ >= cloud_after_ms_ &&
          cloud_cycle_ != static_cast<long>(t_ / cycle)) {
        cloud_cycle_ = static_cast<long>(t_ / cycle);
        cloud_slot_ = Frame{++cloud_seq_, cloud_bytes_, t_, true};
      }
      // writer: the newest camera frame when the controller allows one,
      // else the newest clouds when it allows those
      if (slot_ && slot_->seq != last_sent_ && c_.may_send(t_)) {
        const std::uint32_t gap = last_sent_ > 0 ? slot_->seq - last_sent_ - 1 : 0;
        c_.on_sent(slot_->seq, slot_->bytes, gap, t_);
        // the kernel takes the write at once (the server reports every
        // completed write, acks or not)
        if (acks_) c_.on_written(slot_->bytes, t_);
        queue_.push_back(*slot_);
        last_sent_ = slot_->seq;
      } else if (cloud_slot_ && cloud_slot_->seq != last_cloud_sent_ && c_.may_send_cloud(t_)) {
        Frame f = *cloud_slot_;
        if (const std::size_t cap = c_.cloud_byte_cap(); cap > 0) f.bytes = std::min(f.bytes, cap);
        c_.on_cloud_sent(StreamController::cloud_key(f.seq), f.bytes, t_);
        r.largest_cloud_sent = std::max(r.largest_cloud_sent, f.bytes);
        queue_.push_back(f);
        last_cloud_sent_ = f.seq;
      }
      // bottleneck: `capacity_` bytes/s, FIFO
      budget_ += capacity_ / 1000.0;
      while (!queue_.empty() && budget_ >= static_cast<double>(queue_.front().bytes)) {
        budget_ -= static_cast<double>(queue_.front().bytes);
        const Frame f = queue_.front();
        queue_.pop_front();
        const double arrival = t_ + rtt_ / 2;
        arrivals_.push_back({f, arrival});
        if (!acks_ && !f.cloud) c_.on_written(f.bytes, t_);  // (kernel buffer stands in)
      }
      if (queue_.empty()) budget_ = std::min(budget_, capacity_ / 1000.0);  // no saving up
      while (!arrivals_.empty() && arrivals_.front().second <= t_) {
        const auto [f, at] = arrivals_.front();
        arrivals_.pop_front();
        acks_in_flight_.push_back(
            {f.cloud ? StreamController::cloud_key(f.seq) : f.seq, at + rtt_ / 2});
        if (at >= measure_from && f.cloud) {
          ++r.clouds_delivered;
          cloud_bytes += static_cast<double>(f.bytes);
        } else if (at >= measure_from) {
          ++delivered;
          const double d = at - f.published;
          delay_sum += d;
          r.max_delay_ms = std::max(r.max_delay_ms, d);
          if (still_ms_ <= 0 || std::fmod(f.published, moving_ms_ + still_ms_) < moving_ms_)
            r.max_motion_delay_ms = std::max(r.max_motion_delay_ms, d);
        }
      }
      // a bunch: one ack every 2 ms for the first 40 ms of each batch
      const bool reads =
          ack_batch_ms_ <= 0 || (std::fmod(t_, ack_batch_ms_) < 40 && std::fmod(t_, 2) < 1);
      for (int n = 0; reads && !acks_in_flight_.empty() && acks_in_flight_.front().second <= t_ &&
                      (ack_batch_ms_ <= 0 || n < 1);
           ++n) {
        if (acks_) c_.on_acked(acks_in_flight_.front().first, t_);
        acks_in_flight_.pop_front();
      }
      c_.update(t_);
      const StreamLimits& l = c_.limits();
      if (c_.target_fps() < l.max_fps && c_.quality() != l.min_quality) r.invariant_held = false;
      if (c_.target_fps() < l.min_fps || c_.target_fps() > l.max_fps ||
          c_.quality() < l.min_quality || c_.quality() > l.max_quality)
        r.limits_held = false;
    }
    r.delivered_fps = delivered / measure_s;
    r.cloud_bytes_per_s = cloud_bytes / measure_s;
    r.mean_delay_ms = delivered ? delay_sum / delivered : 0;
    r.final_fps = c_.target_fps();
    r.final_quality = c_.quality();
    return r;
  }

 private:
  struct Frame {
    std::uint32_t seq;
    std::size_t bytes;
    double published;
    bool cloud = false;
  };
  StreamController& c_;
  double capacity_, rtt_;
  bool acks_;
  double t_ = 0, next_render_ = 0, budget_ = 0;
  std::uint32_t seq_ = 0, last_sent_ = 0;
  std::optional<Frame> slot_;
  double moving_ms_ = 1, still_ms_ = 0, ack_batch_ms_ = 0;
  std::size_t cloud_bytes_ = 0, bytes_per_quality_ = 0;
  double cloud_after_ms_ = 0;
  long cloud_cycle_ = -1;
  std::uint32_t cloud_seq_ = 0, last_cloud_sent_ = 0;
  std::optional<Frame> cloud_slot_;
  std::deque<Frame> queue_;
  std::deque<std::pair<Frame, double>> arrivals_;
  std::deque<std::pair<std::uint64_t, double>> acks_in_flight_;
};

constexpr double kMbit = 1e6 / 8;  // bytes per second

TEST(StreamControl, TwoMbitKeepsFrameRateAndLatency) {
  StreamController c(StreamLimits{});
  LinkSim link(c, 2 * kMbit, 100);
  const LinkRun r = link.run(30, 10);
  EXPECT_GE(r.delivered_fps, 10.0);
  EXPECT_LT(r.mean_delay_ms, 300.0);
  EXPECT_LT(r.max_delay_ms, 400.0);
  EXPECT_LT(r.final_quality, StreamLimits{}.max_quality);  // it had to give quality up
  EXPECT_TRUE(r.invariant_held);
  EXPECT_TRUE(r.limits_held);
  const StreamStats s = c.stats();
  EXPECT_TRUE(s.acks);
  EXPECT_NEAR(s.delivered_fps, r.delivered_fps, r.delivered_fps * 0.3);
  EXPECT_GT(s.bitrate_kbps, 1000.0);
  EXPECT_LT(s.bitrate_kbps, 2000.0);  // never more than the link carries
  EXPECT_NE(s.grade, StreamGrade::kGood);
}

TEST(StreamControl, FastLinkReachesTheMaximum) {
  StreamController c(StreamLimits{});
  LinkSim link(c, 20 * kMbit, 20);
  const LinkRun r = link.run(20, 5);
  EXPECT_EQ(r.final_quality, 75);
  EXPECT_EQ(r.final_fps, 30);
  EXPECT_GE(r.delivered_fps, 28.0);
  EXPECT_LT(r.mean_delay_ms, 60.0);
  EXPECT_EQ(c.stats().grade, StreamGrade::kGood);
}

TEST(StreamControl, VerySlowLinkGivesQualityUpBeforeFrameRateAndStopsAtTheMinimum) {
  StreamLimits l;
  l.min_fps = 5;
  StreamController c(l);
  LinkSim link(c, 0.5 * kMbit, 100);  // 62.5 KB/s: q30 frames (12 KB) at ~5 fps at most
  const LinkRun r = link.run(30, 10);
  EXPECT_EQ(r.final_quality, l.min_quality);
  EXPECT_LT(r.final_fps, l.max_fps);
  EXPECT_GE(r.final_fps, l.min_fps);
  EXPECT_TRUE(r.invariant_held);  // the frame rate never dropped while quality could
  EXPECT_TRUE(r.limits_held);
  // latency stays bounded by the window even here: no seconds-long queue
  EXPECT_LT(r.mean_delay_ms, 700.0);
}

TEST(StreamControl, RecoversWhenTheLinkGetsFaster) {
  StreamController c(StreamLimits{});
  LinkSim link(c, 1 * kMbit, 60);
  const LinkRun slow = link.run(20, 5);
  EXPECT_LT(slow.final_quality, 50);
  link.set_capacity(20 * kMbit);
  const LinkRun fast = link.run(30, 5);  // the old capacity is forgotten after ~10 s
  EXPECT_EQ(fast.final_quality, 75);
  EXPECT_EQ(fast.final_fps, 30);
  EXPECT_TRUE(fast.invariant_held);
}

TEST(StreamControl, LimitsOfTheStudyBoundEverything) {
  StreamLimits l;
  l.min_fps = 12;
  l.max_fps = 20;
  l.min_quality = 40;
  l.max_quality = 60;
  {
    StreamController c(l);
    LinkSim link(c, 50 * kMbit, 10);
    const LinkRun r = link.run(15, 5);
    EXPECT_EQ(r.final_quality, 60);
    EXPECT_EQ(r.final_fps, 20);
    EXPECT_TRUE(r.limits_held);
  }
  {
    StreamController c(l);
    LinkSim link(c, 0.3 * kMbit, 100);
    const LinkRun r = link.run(20, 5);
    EXPECT_EQ(r.final_quality, 40);
    EXPECT_EQ(r.final_fps, 12);
    EXPECT_TRUE(r.limits_held);
  }
}

TEST(StreamControl, WithoutAcksWritesAreTheMeasure) {
  StreamController c(StreamLimits{});
  LinkSim link(c, 2 * kMbit, 100, /*acks=*/false);
  const LinkRun r = link.run(20, 5);
  EXPECT_FALSE(c.stats().acks);
  EXPECT_EQ(c.window(), 1);
  EXPECT_TRUE(r.limits_held);
  EXPECT_GT(c.stats().delivered_fps, 0.0);
}

TEST(StreamControl, StillSceneChangesNothing) {
  StreamController c(StreamLimits{});
  const int q = c.quality(), fps = c.target_fps();
  for (double t = 0; t < 10000; t += 10) EXPECT_FALSE(c.update(t));
  EXPECT_EQ(c.quality(), q);
  EXPECT_EQ(c.target_fps(), fps);
}

TEST(StreamControl, WindowBoundsUnackedFramesAndStaleAcksExpire) {
  StreamController c(StreamLimits{});
  c.on_sent(1, 1000, 0, 0);
  EXPECT_TRUE(c.on_acked(1, 50));   // ack mode from now on
  EXPECT_FALSE(c.on_acked(1, 60));  // twice: unknown
  EXPECT_FALSE(c.on_acked(99, 60));
  int sent = 0;
  for (std::uint64_t k = 2; k < 20 && c.may_send(100); ++k, ++sent) c.on_sent(k, 1000, 0, 100);
  EXPECT_EQ(sent, c.window());
  EXPECT_GE(sent, 2);
  EXPECT_FALSE(c.may_send(100 + StreamController::kAckTimeoutMs - 1));
  EXPECT_TRUE(c.may_send(100 + StreamController::kAckTimeoutMs + 1));  // the client went quiet
}

// Issue 19: the object clouds of each rest (120 KB, as the head camera's
// segmentation gives) on a 2 Mbit/s, 100 ms link while the head turns for
// 2 s and rests for 1.5 s: they stay inside the window and their share of
// the link (thinned to ~150 ms of it), camera frames keep >= 10 fps and
// their latency while the head turns, and every rest's clouds arrive.
TEST(StreamControl, CloudsOfEachRestFitTheWindowAndTheirShareOfASlowLink) {
  StreamController c(StreamLimits{});
  LinkSim link(c, 2 * kMbit, 100);
  link.set_motion(2000, 1500);
  link.set_clouds(120 * 1000, 300);
  const LinkRun r = link.run(35, 14);  // four cycles measured
  EXPECT_EQ(r.clouds_delivered, 4);    // one per rest: none starved
  // a cloud frame takes at most ~150 ms of the link, so a command at rest
  // waits for at most that behind it
  EXPECT_GT(r.largest_cloud_sent, 0u);
  EXPECT_LE(r.largest_cloud_sent, static_cast<std::size_t>(0.2 * 2 * kMbit));
  EXPECT_LT(r.cloud_bytes_per_s, 0.25 * 2 * kMbit);
  // camera frames: the frame rate while moving (4/7 of the time) and latency
  EXPECT_GE(r.delivered_fps / (2000.0 / 3500.0), 10.0);
  EXPECT_LT(r.max_motion_delay_ms, 400.0);
  EXPECT_LT(r.mean_delay_ms, 300.0);
  EXPECT_TRUE(r.limits_held);
  EXPECT_GT(c.stats().link_kbps, 1500.0);
  EXPECT_LT(c.stats().link_kbps, 2500.0);
}

// Frames of 12 KB at the minimum quality, with the clouds of each rest: at
// a low frame rate the stream sends less than the 2 Mbit/s link carries and
// its acks come back at the renderer's pace. Those samples must not pull the
// link estimate down to that pace (in the browser test the estimate sat at
// ~1.2 Mbit/s and the frame rate at its floor of 10). This simulation did
// not show the ratchet before the app-limited rule either; it holds the
// figures the rule must keep.
TEST(StreamControl, ARendererPacedStreamDoesNotTakeItsOwnPaceForTheLink) {
  StreamController c(StreamLimits{});
  LinkSim link(c, 2 * kMbit, 100);
  link.set_bytes_per_quality(600);  // q20 = 12 KB, q75 = 45 KB
  link.set_motion(2000, 1500);
  link.set_clouds(120 * 1000, 300);
  const LinkRun r = link.run(60, 20);
  EXPECT_GT(c.stats().link_kbps, 1600.0);
  EXPECT_LT(c.stats().link_kbps, 2500.0);
  EXPECT_GT(r.final_fps, 10);  // above the floor: the link has room for it
  EXPECT_GE(r.delivered_fps / (2000.0 / 3500.0), 11.0);
  EXPECT_LT(r.mean_delay_ms, 300.0);
  EXPECT_TRUE(r.limits_held);
}

// A page that acknowledges in bunches (every 150 ms) must not look like a
// faster link: the bottleneck rate is measured over runs of frames.
TEST(StreamControl, BunchedAcksDoNotInflateTheBottleneckRate) {
  StreamController c(StreamLimits{});
  LinkSim link(c, 2 * kMbit, 100);
  link.set_ack_batches(150);
  const LinkRun r = link.run(30, 10);
  EXPECT_GT(c.stats().link_kbps, 0.0);
  EXPECT_LT(c.stats().link_kbps, 3000.0);
  EXPECT_LT(r.mean_delay_ms, 400.0);
  EXPECT_TRUE(r.limits_held);
}

TEST(StreamControl, CloudFramesWaitForCameraFramesAndTakeAWindowSlot) {
  StreamController c(StreamLimits{});
  EXPECT_TRUE(c.may_send_cloud(0));  // no acks yet (an old client): never held
  EXPECT_EQ(c.cloud_byte_cap(), 0u);
  c.on_sent(StreamController::camera_key(0, 1), 20000, 0, 0);
  ASSERT_TRUE(c.on_acked(StreamController::camera_key(0, 1), 150));  // ack mode
  c.on_sent(StreamController::camera_key(0, 2), 20000, 0, 200);
  EXPECT_FALSE(c.may_send_cloud(210));  // a camera frame is on its way
  ASSERT_TRUE(c.on_acked(StreamController::camera_key(0, 2), 350));
  EXPECT_TRUE(c.may_send_cloud(360));
  c.on_cloud_sent(StreamController::cloud_key(1), 100000, 360);
  EXPECT_FALSE(c.may_send_cloud(361));  // one at a time
  // the cloud holds one slot: camera frames fill the rest of the window
  int sent = 0;
  for (std::uint32_t k = 3; k < 20 && c.may_send(370); ++k, ++sent)
    c.on_sent(StreamController::camera_key(0, k), 20000, 0, 370);
  EXPECT_EQ(sent, c.window() - 1);
  // its ack frees it (and is not taken for a camera frame's)
  EXPECT_TRUE(c.on_acked(StreamController::cloud_key(1), 900));
  EXPECT_FALSE(c.on_acked(StreamController::camera_key(0, 1), 900));
}

TEST(StreamControl, AStudysLimitsReplaceTheServersAndCrossedEndsFollow) {
  const StreamLimits server;  // 10..30 fps, q 20..75
  StudyStreamLimits study;
  study.max_fps = 15;
  study.max_quality = 50;
  StreamLimits l = within_study(server, study);
  EXPECT_EQ(l.min_fps, 10);
  EXPECT_EQ(l.max_fps, 15);
  EXPECT_EQ(l.min_quality, 20);
  EXPECT_EQ(l.max_quality, 50);
  EXPECT_TRUE(validate(l));
  study = {};
  study.max_fps = 5;       // below the server's minimum: the minimum follows
  study.min_quality = 80;  // above the server's maximum: the maximum follows
  l = within_study(server, study);
  EXPECT_EQ(l.min_fps, 5);
  EXPECT_EQ(l.max_fps, 5);
  EXPECT_EQ(l.min_quality, 80);
  EXPECT_EQ(l.max_quality, 80);
  EXPECT_TRUE(validate(l));
  study = {};
  study.max_fps = 99;  // clamped to the protocol's range
  study.min_quality = 1;
  l = within_study(server, study);
  EXPECT_EQ(l.max_fps, 30);
  EXPECT_EQ(l.min_quality, 10);
  EXPECT_EQ(within_study(server, {}).max_quality, server.max_quality);
  // and the controller keeps to them
  study = {};
  study.max_fps = 12;
  study.max_quality = 40;
  StreamController c(within_study(server, study));
  LinkSim link(c, 50 * kMbit, 10);
  const LinkRun r = link.run(15, 5);
  EXPECT_EQ(r.final_fps, 12);
  EXPECT_EQ(r.final_quality, 40);
  EXPECT_TRUE(r.limits_held);
}

TEST(StreamControl, ValidateNamesTheField) {
  StreamLimits l;
  EXPECT_TRUE(validate(l));
  l.min_fps = 0;
  EXPECT_EQ(validate(l).error().field, "min_fps");
  l = {};
  l.max_fps = 5;
  l.min_fps = 10;
  EXPECT_EQ(validate(l).error().field, "max_fps");
  l = {};
  l.min_quality = 5;
  EXPECT_EQ(validate(l).error().field, "min_quality");
  l = {};
  l.max_quality = 15;  // below the default min_quality (20)
  EXPECT_EQ(validate(l).error().field, "max_quality");
  l = {};
  l.queue_target_ms = 0;
  EXPECT_EQ(validate(l).error().field, "queue_target_ms");
}

}  // namespace
}  // namespace grasplab::live
