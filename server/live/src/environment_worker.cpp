#include "grasplab/live/environment_worker.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <future>
#include <map>
#include <mutex>
#include <thread>

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "grasplab/core/thread_name.hpp"
#include "grasplab/live/binary_frames.hpp"
#include "grasplab/live/rest_views.hpp"

namespace grasplab::live {
namespace {

using nlohmann::json;
using SteadyClock = std::chrono::steady_clock;

json to_json(const Vec3& v) {
  return {{"x", v.x}, {"y", v.y}, {"z", v.z}};
}
json to_json(const Pose& p) {
  return {{"position", to_json(p.position)},
          {"orientation",
           {{"w", p.orientation.w},
            {"x", p.orientation.x},
            {"y", p.orientation.y},
            {"z", p.orientation.z}}},
          {"frame", p.frame}};
}

storage::Arm to_storage(sim::Arm a) {
  return a == sim::Arm::kLeft ? storage::Arm::left : storage::Arm::right;
}

storage::PressureArray to_pressure(
    const std::array<float, sim::GripperReading::kRows * sim::GripperReading::kColumns>& a) {
  storage::PressureArray p;
  p.rows = sim::GripperReading::kRows;
  p.cols = sim::GripperReading::kColumns;
  p.values.assign(a.begin(), a.end());
  return p;
}

// Results the DbWriter thread hands back to the worker. Shared so that a
// late callback after the worker is gone finds a live (closed) inbox.
struct CommitInbox {
  std::mutex mutex;
  std::deque<std::function<void()>> items;
  bool closed = false;
  std::condition_variable cv;
  void post(std::function<void()> f) {
    std::lock_guard lock(mutex);
    if (closed) return;
    items.push_back(std::move(f));
    cv.notify_all();
  }
};

}  // namespace

struct EnvironmentWorker::Impl {
  struct Item {
    std::optional<Command> command;
    TextSink reply;
    std::function<void()> control;
    SteadyClock::time_point received{};
  };
  // Caps set by the participant connection's stream adaptation (any thread).
  std::atomic<int> stream_fps_cap{kMaxFps}, stream_quality_cap{kMaxQuality};
  struct Listener {
    TextSink events;
    FrameNotify frames;
  };
  struct Subscription {
    int fps = 0;  // 0 = off
    int quality = 75;
    std::uint64_t rendered_version = 0;
    // Cadence: a frame is due at next_due (wall clock); each frame moves it
    // on by exactly 1/fps, so the long-run rate never exceeds fps while a
    // turn that comes a little early (up to half a turn) still renders.
    SteadyClock::time_point next_due{};
    std::uint32_t sequence = 0;
    SteadyClock::time_point last_frame_at{};  // wall time of the last frame published
    json camera_model = nullptr;              // the last camera_model event sent
  };

  WorkerOptions opt;
  SystemClock system_clock;
  const Clock* clock = nullptr;
  std::thread thread;

  // queue (I/O threads -> worker)
  std::mutex queue_mutex;
  std::condition_variable queue_cv;
  std::deque<Item> queue;
  std::size_t queued_commands = 0;
  bool stopping = false;
  std::shared_ptr<CommitInbox> inbox = std::make_shared<CommitInbox>();

  // listeners (a callback may remove itself: recursive)
  std::recursive_mutex listener_mutex;
  std::map<int, Listener> listeners;
  int next_listener = 1;

  // latest-wins slots
  mutable std::mutex frame_mutex;
  std::array<PublishedFrame, kCameraCount> frames{};
  PublishedFrame clouds{};

  mutable std::mutex snapshot_mutex;
  WorkerSnapshot snap;
  std::atomic<std::uint64_t> busy{0};
  std::atomic<std::uint64_t> log_dropped{0};

  // ---- worker-thread state ----
  std::unique_ptr<sim::Environment> env;
  std::array<Subscription, kCameraCount> subs{};
  std::optional<SessionInfo> session;
  std::optional<StudyRules> rules;
  std::uint64_t prev_version = 0;
  double version_changed_at = 0;  // sim s of the last scene-version change
  double sim_owed = 0;            // sim s the wall clock owes the world (paced mode), may be < 0
  SteadyClock::time_point last_turn{};
  std::uint64_t rest_version = 0;  // scene version of the last rest segmentation
  // The rest segmentation runs in two halves: the capture (a render) on this
  // thread, the rest (depth noise, cloud, PCL: 40-80 ms, more under load) on
  // the worker's segmentation thread, so commands and frames go on. A
  // pickup waits for one that is out (its demonstration needs the cluster).
  bool segmentation_pending = false;
  std::uint64_t segmentation_epoch = 0;  // bumped at a reset: late results are dropped
  struct SegmentationJob {
    sim::HeadViewCapture capture;
    std::vector<sim::ObjectState> objects;  // poses at the capture
    std::uint64_t scene_version = 0;
    double sim_time = 0;
    std::uint64_t epoch = 0;
  };
  std::thread segmentation_thread;
  std::mutex segmentation_mutex;
  std::condition_variable segmentation_cv;
  std::optional<SegmentationJob> segmentation_job;  // guarded by segmentation_mutex
  bool segmentation_stop = false;                   // guarded by segmentation_mutex
  std::vector<sim::ObjectCluster> rest_clusters;
  // each object's newest rest view, kept while it is hidden but unmoved
  RestViews rest_views;
  int pending_commits = 0;
  std::deque<sim::SimEvent> deferred;
  std::optional<std::int64_t> task_demo_id;  // demonstration awaiting the label
  std::int64_t scene_state_version = 0;
  std::int64_t next_time_remaining_ms = 0;
  SteadyClock::time_point last_state{};
  std::uint64_t state_version = 0;
  std::uint32_t cloud_sequence = 0;
  std::uint64_t frames_rendered = 0, clouds_published = 0, loops = 0;
  // the oldest command since the last head frame, and when its turn began
  SteadyClock::time_point oldest_command{}, oldest_command_turn{};
  std::deque<ResponseTiming> response_timings;  // newest 4096; guarded by snapshot_mutex
  // manual stepping: simulated s still owed to advance() callers, and the
  // callers waiting for it (told the sim time once it is all stepped)
  double manual_owed = 0;
  std::vector<std::function<void(double)>> advance_waiters;

  std::int64_t now_ms() const { return clock->now_ms(); }

  // ---- outbound ----
  void emit(std::string_view type, json body, bool log = true) {
    const std::string msg = event_message(type, now_ms(), body);
    {
      std::lock_guard lock(listener_mutex);
      for (auto& [id, l] : listeners)
        if (l.events) l.events(msg);
    }
    if (log) log_event(type, body);
  }

  void log_event(std::string_view type, const json& body) {
    if (!opt.writer || !session || session->session_id <= 0) return;
    storage::NewEvent e;
    e.session_id = session->session_id;
    e.time_ms = now_ms();
    e.type = std::string(type);
    e.payload_json = body.dump(-1, ' ', false, json::error_handler_t::replace);
    if (e.payload_json.size() > storage::kMaxEventPayload) e.payload_json = "{\"truncated\":true}";
    Status st = opt.writer->submit_with_callback(
        [e = std::move(e)](storage::Store& s) -> Status {
          Result<std::int64_t> r = s.events().append(e);
          if (!r) return r.error();
          return ok_status();
        },
        [](const Status&) {});
    if (!st) ++log_dropped;
  }

  void notify_frame(FrameKind kind, int camera, std::uint32_t seq) {
    std::lock_guard lock(listener_mutex);
    for (auto& [id, l] : listeners)
      if (l.frames) l.frames(kind, camera, seq);
  }

  void save_progress() {
    if (!opt.writer || !session || session->session_id <= 0 || !rules) return;
    const std::int64_t id = session->session_id, score = rules->score();
    storage::SessionMeasures m;
    m.successful_pickups = rules->measures().successful_pickups;
    m.failed_pickups = rules->measures().failed_pickups;
    m.successful_placements = rules->measures().successful_placements;
    m.failed_placements = rules->measures().failed_placements;
    Status st = opt.writer->submit_with_callback(
        [id, score, m](storage::Store& s) { return s.sessions().update_progress(id, score, m); },
        [](const Status&) {});
    if (!st) ++log_dropped;
  }

  // ---- study events ----
  void send_study_events(const std::vector<StudyEvent>& evs,
                         std::optional<std::int64_t> demo_id = std::nullopt,
                         const std::string& store_error = {}) {
    bool score_changed = false;
    for (const StudyEvent& e : evs) {
      json b = json::object();
      switch (e.type) {
        case StudyEventType::kPickupSucceeded:
          b["object"] = e.object;
          b["arm"] = e.arm;
          b["demonstration_id"] = demo_id ? json(*demo_id) : json(nullptr);
          b["stored"] = demo_id.has_value();
          if (!store_error.empty()) b["store_error"] = store_error;
          break;
        case StudyEventType::kPickupFailed:
          b["arm"] = e.arm;
          break;
        case StudyEventType::kLabelRequested:
          b["object"] = e.object;
          b["demonstration_id"] = demo_id ? json(*demo_id) : json(nullptr);
          break;
        case StudyEventType::kPlacementTarget:
        case StudyEventType::kPlacementSucceeded:
        case StudyEventType::kPlacementFailed:
          b["object"] = e.object;
          b["section"] = e.section;
          break;
        case StudyEventType::kScore:
          b["score"] = e.score;
          b["delta"] = e.delta;
          score_changed = true;
          break;
        case StudyEventType::kFeedback:
          b["text"] = e.text;
          b["kind"] = e.kind;
          break;
        case StudyEventType::kIdle:
          b["idle_ms"] = e.idle_ms;
          break;
        case StudyEventType::kOffTableWarning:
          b["active"] = e.active;
          b["object"] = e.object;
          break;
      }
      emit(to_string(e.type), std::move(b));
    }
    // measures change with every pickup/placement, the score with some
    bool measured = score_changed;
    for (const StudyEvent& e : evs)
      measured = measured || e.type == StudyEventType::kPickupSucceeded ||
                 e.type == StudyEventType::kPickupFailed ||
                 e.type == StudyEventType::kPlacementSucceeded ||
                 e.type == StudyEventType::kPlacementFailed;
    if (measured) save_progress();
  }

  // ---- simulator events ----
  void on_sim_events(std::vector<sim::SimEvent> evs) {
    for (sim::SimEvent& e : evs) {
      if (!session) continue;
      // a pickup's demonstration takes its cluster from the rest
      // segmentation, and the gripper state from now
      if (e.type == sim::SimEventType::kPickupSucceeded) wait_for_segmentation();
      if (pending_commits > 0) {
        deferred.push_back(std::move(e));
        continue;
      }
      handle_sim_event(e);
    }
  }

  void handle_sim_event(const sim::SimEvent& e) {
    json logged = {{"object", e.object},
                   {"arm", std::string(sim::arm_name(e.arm))},
                   {"section", e.section},
                   {"sim_time", e.sim_time},
                   {"detail", e.detail}};
    if (e.type == sim::SimEventType::kPickupSucceeded) {
      // base_link: where the fingers closed (the demonstration's gripper
      // pose) and where the pickup was detected (after the lift)
      logged["grasp_pose"] = to_json(e.close_tool_pose);
      logged["lift_pose"] = to_json(e.tool_pose);
    }
    log_event(std::string("sim.") + std::string(sim::to_string(e.type)), logged);
    if (e.type == sim::SimEventType::kPickupSucceeded && opt.writer) {
      Result<storage::NewDemonstration> d = build_demonstration(e);
      if (!d) {
        apply_pickup(e, std::nullopt, d.error().to_string());
        return;
      }
      auto id = std::make_shared<std::int64_t>(0);
      std::shared_ptr<CommitInbox> box = inbox;
      Status st = opt.writer->submit_with_callback(
          [demo = std::move(*d), id](storage::Store& s) -> Status {
            Result<std::int64_t> r = s.demonstrations().add(demo);
            if (!r) return r.error();
            *id = *r;
            return ok_status();
          },
          [this, box, e, id](const Status& st) {
            std::optional<std::int64_t> demo;
            std::string error;
            if (st)
              demo = *id;
            else
              error = st.error().to_string();
            box->post([this, e, demo, error] { on_commit(e, demo, error); });
          });
      if (!st) {
        apply_pickup(e, std::nullopt, st.error().to_string());
        return;
      }
      ++pending_commits;
      return;
    }
    if (e.type == sim::SimEventType::kPickupSucceeded) {
      apply_pickup(e, std::nullopt, {});
      return;
    }
    if (rules) send_study_events(rules->on_sim_event(e));
  }

  void apply_pickup(const sim::SimEvent& e, std::optional<std::int64_t> demo,
                    const std::string& error) {
    task_demo_id = demo;
    if (rules) send_study_events(rules->on_sim_event(e), demo, error);
  }

  void on_commit(const sim::SimEvent& e, std::optional<std::int64_t> demo,
                 const std::string& error) {
    --pending_commits;
    if (session) apply_pickup(e, demo, error);
    release_deferred();
  }

  // Runs what the DbWriter and the segmentation thread handed back, waiting
  // for something to arrive (at most until `deadline`).
  void process_inbox_until(SteadyClock::time_point deadline) {
    std::unique_lock lock(inbox->mutex);
    inbox->cv.wait_until(lock, deadline, [&] { return !inbox->items.empty(); });
    std::deque<std::function<void()>> items;
    items.swap(inbox->items);
    lock.unlock();
    for (auto& f : items) f();
  }

  // Blocks (at most 5 s) until the rest segmentation that is out returns.
  // Rare: it runs while the scene rests with open grippers and a pickup
  // takes a close and a lift after that.
  // Manual stepping waits longer (a loaded machine or a sanitizer build):
  // the segmentation is part of the turn there.
  void wait_for_segmentation() {
    const auto deadline = SteadyClock::now() + std::chrono::seconds(opt.manual_stepping ? 120 : 5);
    while (segmentation_pending && SteadyClock::now() < deadline) process_inbox_until(deadline);
  }

  // Sim events that waited for pending commits, in order, once none is out.
  void release_deferred() {
    while (pending_commits == 0 && !deferred.empty()) {
      sim::SimEvent next = std::move(deferred.front());
      deferred.pop_front();
      if (session) handle_sim_event(next);
    }
  }

  // The demonstration of a pickup: the object's cluster from the last
  // segmentation taken while the scene was at rest with open grippers.
  Result<storage::NewDemonstration> build_demonstration(const sim::SimEvent& e) {
    const RestView* view = rest_views.find(e.object);
    if (!view)
      return make_error("not_found",
                        "the picked object was not visible in any head-camera segmentation since "
                        "it last moved",
                        "cloud");
    const sim::ObjectCluster* cluster = &view->cluster;
    storage::NewDemonstration d;
    d.session_id = session->session_id;
    d.user_id = session->user_id;
    d.condition_id = session->condition_id;
    d.environment_id = opt.environment_id;
    d.time_ms = now_ms();
    d.arm = to_storage(e.arm);
    const sim::GripperReading g = env->gripper(e.arm);
    // the grasp: the tool pose at which the fingers closed on the object
    // (what the learning core's trials execute: approach, close, lift), not
    // the lifted pose of the pickup event (tool_pose, in the event log)
    d.gripper_pose = e.close_tool_pose;
    d.left_finger = to_pressure(g.pads[0]);  // finger on the tool frame's +y side
    d.right_finger = to_pressure(g.pads[1]);
    d.cloud = cluster->segment.cloud;
    if (d.cloud.points.size() > kMaxCloudPoints) d.cloud.points.resize(kMaxCloudPoints);
    Result<std::vector<std::uint8_t>> jpeg = env->render_jpeg(sim::CameraId::kHead, 90);
    if (jpeg) d.head_image_jpeg = std::move(*jpeg);
    storage::GroundTruth gt;
    gt.object_id = e.object;
    gt.object_name = e.object;
    gt.object_pose = e.object_pose;
    gt.object_pose = view->object.pose;  // the pose matching the cloud
    d.ground_truth = gt;
    return d;
  }

  // ---- perception publishing ----
  // Starts the rest segmentation: the capture now, the rest on the
  // segmentation thread; on_segmented() takes the result on this thread.
  void segment_and_publish() {
    if (segmentation_pending) return;
    Result<sim::HeadViewCapture> capture = env->capture_head_view();
    if (!capture) {
      emit("warning", {{"what", "segmentation"}, {"message", capture.error().to_string()}}, false);
      return;
    }
    SegmentationJob job;
    job.capture = std::move(*capture);
    job.objects = env->objects();
    job.scene_version = env->scene_version();
    job.sim_time = env->sim_time();
    job.epoch = segmentation_epoch;
    {
      std::lock_guard lock(segmentation_mutex);
      segmentation_job = std::move(job);
    }
    segmentation_cv.notify_one();
    segmentation_pending = true;
  }

  // The segmentation thread: one job at a time, at a lower CPU priority
  // than the worker (nice +5 for this thread only: Linux keeps nice per
  // thread), so rendering and commands go first.
  void run_segmentation() {
    set_thread_name("seg-" + std::to_string(opt.environment_id));
    (void)setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)),
                      getpriority(PRIO_PROCESS, 0) + 5);
    for (;;) {
      SegmentationJob job;
      {
        std::unique_lock lock(segmentation_mutex);
        segmentation_cv.wait(lock, [&] { return segmentation_stop || segmentation_job; });
        if (segmentation_stop) return;
        job = std::move(*segmentation_job);
        segmentation_job.reset();
      }
      auto result = std::make_shared<Result<std::vector<sim::ObjectCluster>>>(
          sim::Environment::segment_head_view(std::move(job.capture)));
      auto done = std::make_shared<SegmentationJob>(std::move(job));
      inbox->post([this, result, done] { on_segmented(std::move(*result), std::move(*done)); });
    }
  }

  void stop_segmentation_thread() {
    {
      std::lock_guard lock(segmentation_mutex);
      segmentation_stop = true;
    }
    segmentation_cv.notify_all();
    if (segmentation_thread.joinable()) segmentation_thread.join();
  }

  void on_segmented(Result<std::vector<sim::ObjectCluster>> clusters, SegmentationJob job) {
    if (job.epoch != segmentation_epoch) return;  // from before a reset
    segmentation_pending = false;
    if (!clusters) {
      emit("warning", {{"what", "segmentation"}, {"message", clusters.error().to_string()}}, false);
    } else {
      rest_clusters = std::move(*clusters);
      rest_views.update(rest_clusters, job.objects);
      rest_version = job.scene_version;
      publish_clouds(job.sim_time);
    }
  }

  void publish_clouds(double sim_time) {
    std::vector<FrameObject> objs;
    for (const sim::ObjectCluster& c : rest_clusters) {
      FrameObject o;
      o.id = static_cast<std::uint16_t>(std::max(0, c.segment.truth_label));
      const CloudBounds& b = c.segment.bounds;
      o.origin = {0.5 * (b.min[0] + b.max[0]), 0.5 * (b.min[1] + b.max[1]),
                  0.5 * (b.min[2] + b.max[2])};
      o.points = c.segment.cloud.points;
      objs.push_back(std::move(o));
    }
    FrameHeader h;
    h.kind = FrameKind::kObjectClouds;
    h.sequence = ++cloud_sequence;
    h.sim_time = sim_time;
    h.scene_version = rest_version;
    auto bytes = std::make_shared<const std::vector<std::uint8_t>>(encode_cloud_frame(h, objs));
    {
      std::lock_guard lock(frame_mutex);
      clouds = PublishedFrame{std::move(bytes), h.sequence};
    }
    ++clouds_published;
    notify_frame(FrameKind::kObjectClouds, 0, h.sequence);
  }

  // Wall time between regular turns.
  SteadyClock::duration turn_period() const {
    return std::chrono::duration_cast<SteadyClock::duration>(std::chrono::duration<double>(
        opt.speed > 0 ? opt.chunk_seconds / opt.speed : opt.chunk_seconds));
  }

  void render_subscribed() {
    const std::uint64_t version = env->scene_version();
    const auto now = SteadyClock::now();
    for (int c = 0; c < kCameraCount; ++c) {
      Subscription& s = subs[c];
      if (s.fps <= 0 || s.rendered_version == version) continue;
      // the stream adaptation of the participant's connection caps both
      const int fps = std::min(s.fps, stream_fps_cap.load());
      const int quality = std::min(s.quality, stream_quality_cap.load());
      const auto frame_period = std::chrono::duration_cast<SteadyClock::duration>(
          std::chrono::duration<double>(1.0 / fps));
      if (s.sequence > 0 && now < s.next_due - std::min(frame_period, turn_period()) / 2) continue;
      // a response: the first frame after the camera was quiet for 250 ms
      // (what a participant who just moved a gripper waits for)
      const bool response =
          s.sequence == 0 || now - s.last_frame_at > std::chrono::milliseconds(250);
      const auto render_start = SteadyClock::now();
      Result<std::vector<std::uint8_t>> jpeg =
          env->render_jpeg(static_cast<sim::CameraId>(c), quality);
      if (!jpeg) {
        emit("warning", {{"what", "render"}, {"message", jpeg.error().to_string()}}, false);
        s.fps = 0;
        continue;
      }
      s.rendered_version = version;
      s.last_frame_at = SteadyClock::now();
      // on schedule: exactly one period on; late by more than a period (the
      // scene was at rest, or the machine stalled): a period from now
      s.next_due = now - s.next_due > frame_period ? now + frame_period : s.next_due + frame_period;
      FrameHeader h;
      h.kind = FrameKind::kCameraJpeg;
      h.camera = static_cast<std::uint8_t>(c);
      h.sequence = ++s.sequence;
      h.sim_time = env->sim_time();
      h.scene_version = version;
      auto bytes = std::make_shared<const std::vector<std::uint8_t>>(encode_camera_frame(h, *jpeg));
      {
        std::lock_guard lock(frame_mutex);
        frames[c] = PublishedFrame{std::move(bytes), h.sequence};  // latest wins
      }
      ++frames_rendered;
      // the camera model of this frame, whenever it changed (the page
      // projects the placement target into the image with it)
      if (const sim::CameraFrame* cf = env->last_render(static_cast<sim::CameraId>(c))) {
        json model = camera_model_json(*cf);
        if (model != s.camera_model) {
          s.camera_model = model;
          emit("camera_model", std::move(model), false);
        }
      }
      notify_frame(FrameKind::kCameraJpeg, c, h.sequence);
      if (c == static_cast<int>(sim::CameraId::kHead) &&
          oldest_command != SteadyClock::time_point{}) {
        if (response) {
          using Ms = std::chrono::duration<double, std::milli>;
          ResponseTiming t;
          t.queued_ms = Ms(oldest_command_turn - oldest_command).count();
          t.turn_ms = Ms(render_start - oldest_command_turn).count();
          t.render_ms = Ms(SteadyClock::now() - render_start).count();
          std::lock_guard lock(snapshot_mutex);
          if (response_timings.size() >= 4096) response_timings.pop_front();
          response_timings.push_back(t);
        }
        oldest_command = {};
      }
    }
  }

  // camera, image size, pinhole intrinsics (pixels; u right, v down, integer
  // values are pixel centres) and the optical frame (x right, y down, z
  // along the view) in base_link; numbers rounded so a still camera gives
  // the same message.
  static json camera_model_json(const sim::CameraFrame& f) {
    auto r = [](double v, double q) { return std::round(v / q) * q; };
    const Pose& p = f.camera_pose;
    return {{"camera", std::string(sim::to_string(f.camera))},
            {"width", f.intrinsics.width},
            {"height", f.intrinsics.height},
            {"fx", r(f.intrinsics.fx, 1e-3)},
            {"fy", r(f.intrinsics.fy, 1e-3)},
            {"cx", r(f.intrinsics.cx, 1e-3)},
            {"cy", r(f.intrinsics.cy, 1e-3)},
            {"pose",
             {{"position",
               {{"x", r(p.position.x, 1e-5)},
                {"y", r(p.position.y, 1e-5)},
                {"z", r(p.position.z, 1e-5)}}},
              {"orientation",
               {{"w", r(p.orientation.w, 1e-6)},
                {"x", r(p.orientation.x, 1e-6)},
                {"y", r(p.orientation.y, 1e-6)},
                {"z", r(p.orientation.z, 1e-6)}}},
              {"frame", "base_link"}}}};
  }

  json state_json() const {
    json arms = json::array();
    for (sim::Arm a : {sim::Arm::kLeft, sim::Arm::kRight}) {
      const sim::GripperReading g = env->gripper(a);
      arms.push_back({{"arm", std::string(sim::arm_name(a))},
                      {"tool_pose", to_json(g.tool_pose)},
                      {"opening", g.opening},
                      {"closed", g.closed},
                      {"moving", g.arm_moving}});
    }
    const sim::JointState js = env->joint_state();
    json held = nullptr;
    for (const sim::ObjectState& o : env->objects())
      if (o.held_by >= 0) held = o.name;
    return {{"sim_time", env->sim_time()},
            {"scene_version", env->scene_version()},
            {"arms", arms},
            {"head", {{"pan", js.head_pan}, {"tilt", js.head_tilt}}},
            {"held_object", held}};
  }

  // ---- commands ----
  void reply_error(const Command& c, const TextSink& reply, Error e) {
    if (reply) reply(error_message(command_error(c, std::move(e))));
  }

  void handle_command(const Command& c, const TextSink& reply) {
    const std::string op(to_string(c.type));
    const bool needs_session = c.type != CommandType::kHeartbeat &&
                               c.type != CommandType::kSelectCamera &&
                               c.type != CommandType::kFrameAck;
    if (needs_session && !session)
      return reply_error(
          c, reply,
          make_error("invalid_state", "no session is active on this environment", "type"));
    if (rules && c.type != CommandType::kHeartbeat) rules->on_activity();
    json logged = {{"id", c.id}};
    json extra = json::object();
    switch (c.type) {
      case CommandType::kSetGripperTarget: {
        Result<sim::ArmCommandReply> r = env->set_gripper_target(c.arm, c.target);
        if (!r) return reply_error(c, reply, r.error());
        extra = {
            {"arm", std::string(sim::arm_name(c.arm))},    {"reachable", r->reachable},
            {"raised_above_table", r->raised_above_table}, {"position_error", r->position_error},
            {"orientation_error", r->orientation_error},   {"target", to_json(r->target)},
            {"reachable_pose", to_json(r->reachable_pose)}};
        logged["arm"] = extra["arm"];
        logged["target"] = to_json(c.target);
        logged["reachable"] = r->reachable;
        if (reply) reply(ack_message(op, c.id, extra));
        emit("reachability", extra, false);
        break;
      }
      case CommandType::kGripper:
        env->set_gripper_closed(c.arm, c.close);
        logged["arm"] = std::string(sim::arm_name(c.arm));
        logged["action"] = c.close ? "close" : "open";
        if (reply) reply(ack_message(op, c.id, logged));
        break;
      case CommandType::kHead: {
        env->step_head(c.pan_steps, c.tilt_steps);
        const sim::JointState js = env->joint_state();
        extra = {{"pan", js.head_pan}, {"tilt", js.head_tilt}};
        logged["pan_steps"] = c.pan_steps;
        logged["tilt_steps"] = c.tilt_steps;
        if (reply) reply(ack_message(op, c.id, extra));
        break;
      }
      case CommandType::kSelectCamera:
        for (int k = 0; k < kCameraCount; ++k) subs[k].fps = 0;
        set_subscription(c.camera, c.fps, c.quality);
        logged["camera"] = std::string(sim::to_string(c.camera));
        logged["fps"] = c.fps;
        logged["quality"] = c.quality;
        if (reply) reply(ack_message(op, c.id, logged));
        break;
      case CommandType::kLabel: {
        Result<std::vector<StudyEvent>> evs = rules->on_label(c.text);
        if (!evs) return reply_error(c, reply, evs.error());
        logged["text"] = c.text;
        logged["demonstration_id"] = task_demo_id ? json(*task_demo_id) : json(nullptr);
        if (task_demo_id && opt.writer) {
          const std::int64_t id = *task_demo_id;
          // storage keeps <= kMaxLabel bytes: cut at a UTF-8 character boundary
          std::size_t n = std::min(c.text.size(), storage::kMaxLabel);
          while (n < c.text.size() && n > 0 &&
                 (static_cast<unsigned char>(c.text[n]) & 0xC0) == 0x80)
            --n;
          const std::string text = c.text.substr(0, n);
          Status st = opt.writer->submit_with_callback(
              [id, text](storage::Store& s) { return s.demonstrations().set_label(id, text); },
              [](const Status&) {});
          if (!st) ++log_dropped;
        }
        if (reply) reply(ack_message(op, c.id, logged));
        send_study_events(*evs);
        break;
      }
      case CommandType::kInstructions:
        logged["visible"] = c.visible;
        if (reply) reply(ack_message(op, c.id, logged));
        break;
      case CommandType::kHeartbeat: {
        extra = {{"sim_time", env->sim_time()}, {"server_time_ms", now_ms()}};
        if (session && session->ends_at_ms > 0)
          extra["time_remaining_ms"] = std::max<std::int64_t>(0, session->ends_at_ms - now_ms());
        if (reply) reply(ack_message(op, c.id, extra));
        return;  // heartbeats are not logged
      }
      case CommandType::kFrameAck:  // answered by the connection (Session), never queued
        if (reply) reply(ack_message(op, c.id));
        return;
    }
    log_event("command." + op, logged);
  }

  void set_subscription(sim::CameraId camera, int fps, int quality) {
    Subscription& s = subs[static_cast<int>(camera)];
    s.fps = std::clamp(fps, 0, kMaxFps);
    s.quality = std::clamp(quality, kMinQuality, kMaxQuality);
    s.rendered_version = 0;    // a new subscriber gets a frame at once
    s.camera_model = nullptr;  // ... and the camera model with it
    s.next_due = {};
  }

  // ---- session life cycle ----
  void begin(SessionInfo info) {
    if (session) end("replaced");
    json body = {{"protocol", kProtocolVersion},
                 {"session_id", info.session_id},
                 {"environment_id", opt.environment_id},
                 {"feedback", std::string(storage::to_string(info.feedback))},
                 {"ends_at_ms", info.ends_at_ms}};
    if (info.scene_state_json) {
      Status st = env->restore_state(*info.scene_state_json);
      body["scene_restored"] = st.ok();
      if (!st) body["scene_error"] = st.error().to_string();
    }
    scene_state_version = std::max(scene_state_version, info.scene_state_version);
    env->take_events();  // nothing from before the session counts
    rules.emplace(info.feedback, *clock, info.rules_seed);
    session = std::move(info);
    deferred.clear();
    task_demo_id.reset();
    emit("session_start", body);
    // whatever camera is subscribed renders the new session's first frame
    // (and sends its camera model) even if the scene did not change
    for (Subscription& sub : subs) {
      sub.rendered_version = 0;
      sub.camera_model = nullptr;
    }
    if (session->feedback != FeedbackLevel::none)
      emit("score", {{"score", 0}, {"delta", 0}}, false);
    emit("state", state_json(), false);
    next_time_remaining_ms = now_ms();
    segment_and_publish();
    if (opt.manual_stepping) wait_for_segmentation();
  }

  void end(std::string reason) {
    if (!session) return;
    if (!is_session_end_reason(reason)) reason = "aborted";  // only documented reasons go out
    // a pickup being committed is still announced before the end
    const auto deadline = SteadyClock::now() + std::chrono::seconds(10);
    while (pending_commits > 0 && SteadyClock::now() < deadline) process_inbox_until(deadline);
    json body = {{"reason", reason}, {"completion_code", session->completion_code}};
    if (rules->level() != FeedbackLevel::none) {
      body["score"] = rules->score();
      if (session->final_standing) {
        try {
          json standing = session->final_standing(rules->score());
          if (standing.is_object())
            for (auto& [k, v] : standing.items()) body[k] = v;
        } catch (const std::exception&) {
          // no rank then; the session still ends
        }
      }
    }
    const StudyMeasures& m = rules->measures();
    body["measures"] = {{"successful_pickups", m.successful_pickups},
                        {"failed_pickups", m.failed_pickups},
                        {"successful_placements", m.successful_placements},
                        {"failed_placements", m.failed_placements},
                        {"correct_placement_rate", m.correct_placement_rate()}};
    emit("session_end", body);
    save_progress();
    if (opt.writer && session->session_id > 0) {
      const std::int64_t id = session->session_id, t = now_ms();
      const storage::SessionStatus status =
          reason == "aborted" ? storage::SessionStatus::aborted : storage::SessionStatus::completed;
      std::optional<std::string> code;
      if (!session->completion_code.empty()) code = session->completion_code;
      (void)opt.writer->submit_with_callback(
          [id, t, status, code](storage::Store& s) {
            return s.sessions().end(id, t, status, code);
          },
          [](const Status&) {});
    }
    // persist the scene for the next participant, then self-reset
    if (opt.writer && opt.environment_id > 0) {
      const std::int64_t env_id = opt.environment_id, expected = scene_state_version, t = now_ms();
      auto state = std::make_shared<std::string>(env->save_state());
      std::shared_ptr<CommitInbox> box = inbox;
      auto version = std::make_shared<std::int64_t>(0);
      (void)opt.writer->submit_with_callback(
          [env_id, expected, t, state, version](storage::Store& s) -> Status {
            Result<std::int64_t> v = s.environments().save_scene_state(env_id, *state, expected, t);
            if (!v) return v.error();
            *version = *v;
            return ok_status();
          },
          [this, box, version](const Status& st) {
            if (st) box->post([this, version] { scene_state_version = *version; });
          });
    }
    env->prepare_next_session(opt.environment.seed + static_cast<std::uint64_t>(loops));
    session.reset();
    rules.reset();
    deferred.clear();
    pending_commits = 0;
    rest_views.clear();  // the next session's scene is rearranged
    segmentation_pending = false;
    ++segmentation_epoch;
    oldest_command = {};
    task_demo_id.reset();
    for (Subscription& s : subs) s.fps = 0;
  }

  // ---- the loop ----
  void run_turn() {
    // commit results first (they may release deferred events)
    {
      std::deque<std::function<void()>> items;
      {
        std::lock_guard lock(inbox->mutex);
        items.swap(inbox->items);
      }
      for (auto& f : items) f();
    }
    std::deque<Item> items;
    {
      std::lock_guard lock(queue_mutex);
      items.swap(queue);
      queued_commands = 0;
    }
    bool had_commands = false;
    const auto turn_start = SteadyClock::now();
    for (Item& it : items) {
      had_commands = had_commands || it.command.has_value();
      const bool moves = it.command && (it.command->type == CommandType::kSetGripperTarget ||
                                        it.command->type == CommandType::kGripper ||
                                        it.command->type == CommandType::kHead);
      if (moves && oldest_command == SteadyClock::time_point{}) {
        oldest_command = it.received;
        oldest_command_turn = turn_start;
      }
      try {
        if (it.command)
          handle_command(*it.command, it.reply);
        else if (it.control)
          it.control();
      } catch (const std::exception& ex) {
        // a worker loop never dies from one message
        if (it.command) reply_error(*it.command, it.reply, make_error("internal", ex.what()));
      }
    }
    env->step(seconds_to_step(had_commands));
    ++loops;
    on_sim_events(env->take_events());
    const std::uint64_t version = env->scene_version();
    if (version != prev_version) {
      prev_version = version;
      version_changed_at = env->sim_time();
    }
    const sim::GripperReading gl = env->gripper(sim::Arm::kLeft);
    const sim::GripperReading gr = env->gripper(sim::Arm::kRight);
    // at rest (no visible change for rest_seconds of simulated time) with
    // open grippers: the segmentation a later pickup will use
    const bool settled = env->sim_time() - version_changed_at >=
                             std::max(opt.rest_seconds, opt.chunk_seconds) - 1e-9 &&
                         !gl.closed && !gr.closed && !gl.arm_moving && !gr.arm_moving;
    if (session && settled && version != rest_version && !segmentation_pending) {
      segment_and_publish();
      if (opt.manual_stepping) wait_for_segmentation();
    }
    render_subscribed();
    if (session) {
      if (rules) send_study_events(rules->tick());
      const auto now = SteadyClock::now();
      if (version != state_version && now - last_state > std::chrono::milliseconds(200)) {
        state_version = version;
        last_state = now;
        emit("state", state_json(), false);
      }
      const std::int64_t t = now_ms();
      if (session->ends_at_ms > 0) {
        if (t >= session->ends_at_ms) {
          emit("time_remaining", {{"remaining_ms", 0}}, false);
          end("slot_ended");
        } else if (t >= next_time_remaining_ms) {
          next_time_remaining_ms = t + opt.time_remaining_interval_ms;
          emit("time_remaining", {{"remaining_ms", session->ends_at_ms - t}}, false);
        }
      }
    }
    std::lock_guard lock(snapshot_mutex);
    snap.sim_time = env->sim_time();
    snap.scene_version = version;
    snap.arm_moving = {gl.arm_moving, gr.arm_moving};
    snap.closed = {gl.closed, gr.closed};
    snap.loops = loops;
    snap.session_active = session.has_value();
    snap.score = rules ? rules->score() : 0;
    snap.measures = rules ? rules->measures() : StudyMeasures{};
    snap.frames_rendered = frames_rendered;
    snap.clouds_published = clouds_published;
    snap.commands_busy = busy.load();
    snap.event_log_dropped = log_dropped.load();
    snap.ends_at_ms = session ? session->ends_at_ms : 0;
  }

  // Tells the advance() callers once everything they asked for is stepped.
  void finish_advances() {
    if (manual_owed > 0 || advance_waiters.empty()) return;
    std::vector<std::function<void(double)>> waiters;
    waiters.swap(advance_waiters);
    for (auto& w : waiters) w(env->sim_time());
  }

  // Simulated seconds the coming turn steps. Unpaced (speed 0): one chunk
  // per turn. Paced: the whole physics steps the wall clock owes since the
  // last turn; a turn woken by a command steps at least one physics step at
  // once (so its effect reaches the next frame without waiting for the
  // tick), borrowing at most one chunk ahead of the wall clock.
  double seconds_to_step(bool had_commands) {
    const double dt = env->config().time_step;
    if (opt.manual_stepping) {
      // whole physics steps, at most one chunk per turn
      const long chunk = std::max(1L, std::lround(opt.chunk_seconds / dt));
      const long n = std::min(chunk, std::lround(manual_owed / dt));
      manual_owed = n > 0 ? manual_owed - static_cast<double>(n) * dt : 0;
      if (manual_owed < 0.5 * dt) manual_owed = 0;
      return static_cast<double>(std::max(0L, n)) * dt;
    }
    if (opt.speed <= 0) return opt.chunk_seconds;
    const auto now = SteadyClock::now();
    if (last_turn != SteadyClock::time_point{})
      sim_owed += std::chrono::duration<double>(now - last_turn).count() * opt.speed;
    last_turn = now;
    // fell far behind (a stall, a slow machine): drop the debt, keep running
    sim_owed = std::min(sim_owed, 0.25 * opt.speed + opt.chunk_seconds);
    long n = static_cast<long>(std::floor(sim_owed / dt + 1e-9));
    if (n <= 0 && had_commands && sim_owed > -opt.chunk_seconds) n = 1;
    if (n <= 0) return 0;
    sim_owed -= static_cast<double>(n) * dt;
    return static_cast<double>(n) * dt;
  }

  void run() {
    // Turns come every chunk_seconds / speed of wall time, and earlier when
    // a command arrives (at most one turn per kMinTurnGap).
    constexpr auto kMinTurnGap = std::chrono::milliseconds(2);
    const auto period = std::chrono::duration_cast<SteadyClock::duration>(
        std::chrono::duration<double>(opt.speed > 0 ? opt.chunk_seconds / opt.speed : 0.0));
    auto next_tick = SteadyClock::now();
    for (;;) {
      {
        std::lock_guard lock(queue_mutex);
        if (stopping && queue.empty()) break;
      }
      const auto turn_start = SteadyClock::now();
      try {
        run_turn();
        finish_advances();
      } catch (const std::exception& ex) {
        emit("warning", {{"what", "worker"}, {"message", ex.what()}}, false);
      }
      if (opt.manual_stepping) {
        // nothing owed: wait for a command (or poll the commit inbox)
        if (manual_owed <= 0) {
          std::unique_lock lock(queue_mutex);
          queue_cv.wait_for(lock, std::chrono::milliseconds(5),
                            [&] { return stopping || !queue.empty(); });
        }
      } else if (opt.speed > 0) {
        auto now = SteadyClock::now();
        if (now >= next_tick) {
          next_tick += period;
          if (next_tick < now - std::chrono::milliseconds(250)) next_tick = now + period;
        }
        std::unique_lock lock(queue_mutex);
        queue_cv.wait_until(lock, std::min(next_tick, turn_start + kMinTurnGap),
                            [&] { return stopping; });
        queue_cv.wait_until(lock, next_tick, [&] { return stopping || !queue.empty(); });
      }
    }
    if (session) end("server_stopped");
    manual_owed = 0;
    finish_advances();
    std::lock_guard lock(inbox->mutex);
    inbox->closed = true;
    inbox->items.clear();
  }

  void post_control(std::function<void()> f) {
    std::lock_guard lock(queue_mutex);
    if (stopping) return;
    queue.push_back(Item{std::nullopt, nullptr, std::move(f)});
    queue_cv.notify_all();
  }
};

EnvironmentWorker::EnvironmentWorker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Result<std::unique_ptr<EnvironmentWorker>> EnvironmentWorker::start(WorkerOptions options) {
  if (!(options.chunk_seconds >= 1.0 / 240.0 && options.chunk_seconds <= 0.5))
    return make_error("out_of_range", "chunk_seconds must be in 1/240 .. 0.5 s", "chunk_seconds");
  if (!(options.speed >= 0 && options.speed <= 1000))
    return make_error("out_of_range", "speed must be in 0..1000 (0 = unthrottled)", "speed");
  if (!(options.rest_seconds >= 0 && options.rest_seconds <= 5))
    return make_error("out_of_range", "rest_seconds must be in 0 .. 5 s", "rest_seconds");
  if (options.queue_capacity < 1 || options.queue_capacity > 4096)
    return make_error("out_of_range", "queue_capacity must be in 1..4096", "queue_capacity");
  auto impl = std::make_unique<Impl>();
  impl->opt = std::move(options);
  impl->clock = impl->opt.clock ? impl->opt.clock : &impl->system_clock;
  Impl* p = impl.get();
  std::promise<Status> ready;
  std::future<Status> ready_f = ready.get_future();
  p->thread = std::thread([p, &ready] {
    set_thread_name("env-" + std::to_string(p->opt.environment_id));
    // the Environment (and its OSMesa context) lives on this thread
    Result<std::unique_ptr<sim::Environment>> env = sim::Environment::create(p->opt.environment);
    if (!env) {
      ready.set_value(env.error());
      return;
    }
    p->env = std::move(*env);
    p->prev_version = p->env->scene_version();
    p->segmentation_thread = std::thread([p] { p->run_segmentation(); });
    ready.set_value(ok_status());
    p->run();
    p->stop_segmentation_thread();
    p->env.reset();
  });
  Status st = ready_f.get();
  if (!st) {
    p->thread.join();
    return st.error();
  }
  return std::unique_ptr<EnvironmentWorker>(new EnvironmentWorker(std::move(impl)));
}

EnvironmentWorker::~EnvironmentWorker() {
  stop();
}

void EnvironmentWorker::stop() {
  {
    std::lock_guard lock(impl_->queue_mutex);
    impl_->stopping = true;
    impl_->queue_cv.notify_all();
  }
  if (impl_->thread.joinable()) impl_->thread.join();
}

Status EnvironmentWorker::submit(const Command& command, TextSink reply) {
  std::lock_guard lock(impl_->queue_mutex);
  if (impl_->stopping) return make_error("stopped", "the environment is shutting down", "type");
  if (impl_->queued_commands >= impl_->opt.queue_capacity) {
    ++impl_->busy;
    return make_error("busy",
                      "the environment's command queue is full (" +
                          std::to_string(impl_->opt.queue_capacity) + "); retry shortly",
                      "type");
  }
  impl_->queue.push_back(Impl::Item{command, std::move(reply), nullptr, SteadyClock::now()});
  ++impl_->queued_commands;
  impl_->queue_cv.notify_all();
  return ok_status();
}

int EnvironmentWorker::add_listener(TextSink events, FrameNotify frames) {
  std::lock_guard lock(impl_->listener_mutex);
  const int id = impl_->next_listener++;
  impl_->listeners[id] = Impl::Listener{std::move(events), std::move(frames)};
  return id;
}

void EnvironmentWorker::remove_listener(int id) {
  std::lock_guard lock(impl_->listener_mutex);
  impl_->listeners.erase(id);
}

void EnvironmentWorker::begin_session(SessionInfo info) {
  Impl* p = impl_.get();
  p->post_control([p, info = std::move(info)]() mutable { p->begin(std::move(info)); });
}

void EnvironmentWorker::end_session(std::string reason) {
  Impl* p = impl_.get();
  p->post_control([p, reason = std::move(reason)] { p->end(reason); });
}

void EnvironmentWorker::send_current_state(TextSink to) {
  Impl* p = impl_.get();
  p->post_control([p, to = std::move(to)] {
    if (!to) return;
    to(event_message("state", p->now_ms(), p->state_json()));
    if (!p->session || !p->rules) return;
    const StudyRules& r = *p->rules;
    if (r.phase() == TaskPhase::kLabel) {
      to(event_message(
          "label_requested", p->now_ms(),
          {{"object", r.task_object()},
           {"demonstration_id", p->task_demo_id ? json(*p->task_demo_id) : json(nullptr)},
           {"repeated", true}}));
    } else if (r.phase() == TaskPhase::kPlace && r.placement_target() >= 0) {
      to(event_message(
          "placement_target", p->now_ms(),
          {{"object", r.task_object()}, {"section", r.placement_target()}, {"repeated", true}}));
    }
  });
}

void EnvironmentWorker::subscribe(sim::CameraId camera, int fps, int quality) {
  Impl* p = impl_.get();
  p->post_control([p, camera, fps, quality] { p->set_subscription(camera, fps, quality); });
}

void EnvironmentWorker::set_stream_caps(int fps, int quality) {
  impl_->stream_fps_cap = std::clamp(fps, kMinFps, kMaxFps);
  impl_->stream_quality_cap = std::clamp(quality, kMinQuality, kMaxQuality);
}

PublishedFrame EnvironmentWorker::latest_frame(sim::CameraId camera) const {
  std::lock_guard lock(impl_->frame_mutex);
  return impl_->frames[static_cast<int>(camera)];
}

PublishedFrame EnvironmentWorker::latest_clouds() const {
  std::lock_guard lock(impl_->frame_mutex);
  return impl_->clouds;
}

WorkerSnapshot EnvironmentWorker::snapshot() const {
  std::lock_guard lock(impl_->snapshot_mutex);
  return impl_->snap;
}

std::vector<ResponseTiming> EnvironmentWorker::take_response_timings() {
  std::deque<ResponseTiming> taken;
  {
    std::lock_guard lock(impl_->snapshot_mutex);
    taken.swap(impl_->response_timings);
  }
  return {taken.begin(), taken.end()};
}

std::string EnvironmentWorker::heartbeat_ack(std::int64_t command_id) const {
  const WorkerSnapshot s = snapshot();
  const std::int64_t now = impl_->now_ms();
  json extra = {{"sim_time", s.sim_time}, {"server_time_ms", now}};
  if (s.session_active && s.ends_at_ms > 0)
    extra["time_remaining_ms"] = std::max<std::int64_t>(0, s.ends_at_ms - now);
  return ack_message(to_string(CommandType::kHeartbeat), command_id, extra);
}

Result<double> EnvironmentWorker::advance(double sim_seconds) {
  if (!impl_->opt.manual_stepping)
    return make_error("invalid_state", "advance() needs WorkerOptions::manual_stepping",
                      "manual_stepping");
  if (!(sim_seconds >= 0 && sim_seconds <= 600))
    return make_error("out_of_range", "sim_seconds must be in 0..600", "sim_seconds");
  auto done = std::make_shared<std::promise<double>>();
  std::future<double> f = done->get_future();
  Impl* p = impl_.get();
  {
    std::lock_guard lock(p->queue_mutex);
    if (p->stopping) return make_error("stopped", "the environment is shutting down", "advance");
    p->queue.push_back(Impl::Item{std::nullopt, nullptr, [p, sim_seconds, done] {
                                    p->manual_owed += sim_seconds;
                                    p->advance_waiters.push_back(
                                        [done](double t) { done->set_value(t); });
                                  }});
    p->queue_cv.notify_all();
  }
  return f.get();
}

void EnvironmentWorker::drain() {
  auto done = std::make_shared<std::promise<void>>();
  std::future<void> f = done->get_future();
  {
    std::lock_guard lock(impl_->queue_mutex);
    if (impl_->stopping) return;
    impl_->queue.push_back(Impl::Item{std::nullopt, nullptr, [done] { done->set_value(); }});
    impl_->queue_cv.notify_all();
  }
  f.wait();
}

}  // namespace grasplab::live
