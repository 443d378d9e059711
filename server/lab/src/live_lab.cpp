// LiveLab: environment workers behind the /ws endpoint (see live_lab.hpp).
#include "grasplab/lab/live_lab.hpp"
#include "grasplab/core/thread_name.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

#include <nlohmann/json.hpp>

#include "grasplab/live/environment_worker.hpp"
#include "grasplab/live/protocol.hpp"
#include "grasplab/live/session.hpp"
#include "grasplab/live/stream_control.hpp"
#include "grasplab/server/app.hpp"
#include "grasplab/server/http_server.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/storage/db_writer.hpp"
#include "grasplab/storage/pg_store.hpp"
#include "grasplab/storage/sqlite_store.hpp"
#include "grasplab/trials/demonstration_import.hpp"
#include "grasplab/trials/object_intake.hpp"

namespace grasplab::lab {

using json = nlohmann::json;

namespace {

// A completion code a participant copies into a crowd platform: 10
// characters without look-alikes (no 0/O, 1/I/l).
std::string new_completion_code() {
  static constexpr char kAlphabet[] = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789";
  std::random_device rd;  // /dev/urandom on Linux
  std::string code;
  for (int i = 0; i < 10; ++i) code.push_back(kAlphabet[rd() % (sizeof kAlphabet - 1)]);
  return code;
}

// The simulator side of the object library routes (server::ObjectServices).
server::ObjectServices object_services() {
  server::ObjectServices o;
  o.intake = [](const std::vector<storage::ObjectFile>& files,
                const std::string& description_file) -> Result<server::ObjectIntakeReply> {
    trials::IntakeOptions io;
    io.description_file = description_file;
    Result<trials::IntakeResult> r = trials::intake_object(files, io);
    if (!r) return r.error();
    return server::ObjectIntakeReply{std::move(r->object), std::move(r->problems)};
  };
  o.check_set = [](storage::Store& db,
                   const std::string& object_set) -> Result<server::ObjectSetCheck> {
    Result<trials::ResolvedObjectSet> r = trials::resolve_object_set(db, object_set);
    if (!r) return r.error();
    server::ObjectSetCheck c;
    for (const sim::ObjectSpec& s : r->objects) c.objects.push_back(s.name);
    c.problems = std::move(r->problems);
    return c;
  };
  o.import_demonstrations = [](storage::Store& db, const std::vector<storage::ObjectFile>& files,
                               const std::string& study, bool skip_bad, bool dry_run,
                               std::int64_t now_ms) -> Result<server::DemonstrationImportReply> {
    trials::ImportOptions io;
    io.study = study;
    io.skip_bad = skip_bad;
    io.dry_run = dry_run;
    io.source = "an upload";
    io.now_ms = now_ms;
    Result<trials::ImportReport> r = trials::import_demonstration_files(&db, files, io);
    if (!r) return r.error();
    server::DemonstrationImportReply out;
    out.files = r->files;
    out.imported = r->imported;
    out.would_import = r->would_import;
    out.rejected = std::move(r->rejected);
    out.study_id = r->study_id;
    out.study_name = r->study_name;
    out.per_label.assign(r->per_label.begin(), r->per_label.end());
    out.stored = r->stored;
    return out;
  };
  o.builtin_objects = trials::builtin_object_names();
  o.builtin_sets = {"default", "property", "all"};
  return o;
}

std::optional<std::int64_t> query_id(const server::HttpRequest& req, const char* name,
                                     Status& error) {
  auto v = req.query_param(name);
  if (!v) return std::nullopt;
  try {
    std::size_t pos = 0;
    const long long id = std::stoll(*v, &pos);
    if (pos == v->size() && id > 0) return id;
  } catch (...) {
  }
  error = make_error("invalid_argument", std::string(name) + " must be a positive integer", name);
  return std::nullopt;
}

// A study's stream limits (storage: a JSON object checked by the study
// routes); members that are missing or not integers stay unset.
live::StudyStreamLimits study_stream_limits(const storage::Study& study) {
  live::StudyStreamLimits l;
  const json j = json::parse(study.stream_limits_json, nullptr, false);
  if (!j.is_object()) return l;
  auto get = [&](const char* name, std::optional<int>& out) {
    if (auto it = j.find(name); it != j.end() && it->is_number_integer())
      out = static_cast<int>(std::clamp<std::int64_t>(it->get<std::int64_t>(), 0, 1000));
  };
  get("min_fps", l.min_fps);
  get("max_fps", l.max_fps);
  get("min_quality", l.min_quality);
  get("max_quality", l.max_quality);
  return l;
}

bool is_type(const std::string& message, std::string_view type) {
  // events are emitted with "type" first: {"type":"session_end",...}
  const std::string prefix = "{\"type\":\"" + std::string(type) + "\"";
  return message.compare(0, prefix.size(), prefix) == 0 ||
         message.find("\"type\":\"" + std::string(type) + "\"") != std::string::npos;
}

class LiveHandler;

// A sink that sends to one connection while it lives.
std::function<void(const std::string&)> text_to(const std::shared_ptr<server::WsChannel>& channel) {
  std::weak_ptr<server::WsChannel> weak = channel;
  return [weak](const std::string& msg) {
    if (auto c = weak.lock()) c->send_text(msg);
  };
}

}  // namespace

struct LiveLab::Impl : std::enable_shared_from_this<LiveLab::Impl> {
  server::App& app;
  LiveLabOptions opt;
  SystemClock system_clock;
  const Clock* clock = nullptr;

  std::mutex reader_mu;
  std::unique_ptr<storage::Store> reader;  // lab reads (environments, sessions, conditions)
  std::unique_ptr<storage::DbWriter> writer;

  struct Env {
    std::unique_ptr<live::EnvironmentWorker> worker;
    int lab_listener = 0;
    bool first_session = true;               // restore the stored scene once
    std::optional<std::int64_t> session_id;  // bound participant session
    std::string completion_code;
    std::weak_ptr<LiveHandler> participant;
    std::vector<std::weak_ptr<LiveHandler>> spectators;
  };
  mutable std::mutex mu;
  std::map<std::int64_t, std::unique_ptr<Env>> envs;
  bool stopped = false;

  // control thread: App calls after worker-side session ends
  std::mutex control_mu;
  std::condition_variable control_cv;
  std::deque<std::function<void()>> control_jobs;
  bool control_stop = false;
  std::thread control;

  Impl(server::App& a, LiveLabOptions o) : app(a), opt(std::move(o)) {
    clock = opt.clock ? opt.clock : &system_clock;
  }

  void log(const std::string& line) const {
    if (opt.log)
      opt.log(line);
    else
      std::fprintf(stderr, "%s\n", line.c_str());
  }

  void post_control(std::function<void()> job) {
    {
      std::lock_guard lock(control_mu);
      if (control_stop) return;
      control_jobs.push_back(std::move(job));
    }
    control_cv.notify_one();
  }

  void run_control() {
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock lock(control_mu);
        control_cv.wait(lock, [&] { return control_stop || !control_jobs.empty(); });
        if (control_jobs.empty()) return;
        job = std::move(control_jobs.front());
        control_jobs.pop_front();
      }
      try {
        job();
      } catch (const std::exception& e) {
        log(std::string("live lab: control job failed: ") + e.what());
      }
    }
  }

  // Starts the worker of an environment (mu held by the caller).
  Result<Env*> ensure_env_locked(std::int64_t environment_id) {
    if (stopped) return make_error("unavailable", "the server is stopping", "");
    if (auto it = envs.find(environment_id); it != envs.end()) return it->second.get();
    storage::Environment record;
    Result<trials::ResolvedObjectSet> objects = Error{};
    {
      // a library set loads its objects' meshes through the importer here
      // (once per environment start)
      std::lock_guard lock(reader_mu);
      auto e = reader->environments().get(environment_id);
      if (!e) return e.error();
      record = std::move(*e);
      objects = trials::resolve_object_set(*reader, record.object_set);
    }
    if (!objects) return objects.error();
    for (const std::string& p : objects->problems)
      log("live lab: environment " + std::to_string(environment_id) + ": " + p);
    live::WorkerOptions wo;
    wo.environment.seed = static_cast<std::uint64_t>(std::max<std::int64_t>(1, record.seed));
    wo.environment.objects = std::move(objects->objects);
    wo.environment.varied_poses = objects->varied_poses;
    wo.environment_id = record.id;
    wo.speed = opt.sim_speed;
    wo.manual_stepping = opt.manual_stepping;
    wo.queue_capacity = opt.command_queue;
    wo.writer = writer.get();
    wo.clock = clock;
    wo.time_remaining_interval_ms = opt.time_remaining_interval_ms;
    auto worker = live::EnvironmentWorker::start(std::move(wo));
    if (!worker) {
      Error e = worker.error();
      e.message = "environment " + std::to_string(environment_id) + ": " + e.message;
      return e;
    }
    auto env = std::make_unique<Env>();
    env->worker = std::move(*worker);
    // the lab hears every session end of this environment (slot over on the
    // worker). Handled on the control thread, not in the callback: the worker
    // calls its listeners under its listener lock, and `mu` is held here
    // while listeners are added (lock order: mu, then the listener lock).
    std::weak_ptr<Impl> weak = weak_from_this();
    env->lab_listener = env->worker->add_listener([weak, environment_id](const std::string& msg) {
      if (!is_type(msg, "session_end")) return;
      if (auto self = weak.lock())
        self->post_control([weak, environment_id, msg] {
          if (auto s = weak.lock()) s->on_worker_session_end(environment_id, msg);
        });
    });
    Env* raw = env.get();
    envs.emplace(environment_id, std::move(env));
    log("live lab: environment " + std::to_string(environment_id) + " (" + record.name +
        ", objects '" + record.object_set + "') ready");
    return raw;
  }

  // Control thread: a session ended on the environment (its deadline, or
  // ended by us). When it is still bound, the App stores the end. The
  // event's completion code names the session: by now the environment may
  // be bound to the next participant, whose session must not end with it.
  void on_worker_session_end(std::int64_t environment_id, const std::string& msg) {
    std::optional<std::int64_t> session;
    std::string code, ended_code;
    bool aborted = false;
    try {
      const json j = json::parse(msg);
      aborted = j.value("reason", "") == "aborted";
      ended_code = j.value("completion_code", "");
    } catch (...) {
    }
    {
      std::lock_guard lock(mu);
      auto it = envs.find(environment_id);
      if (it == envs.end() || !it->second->session_id) return;  // ended by us: already handled
      if (!ended_code.empty() && it->second->completion_code != ended_code) return;
      session = it->second->session_id;
      code = it->second->completion_code;
      it->second->session_id.reset();
      it->second->completion_code.clear();
    }
    if (auto st = app.finish_participant_session(*session, code, aborted); !st)
      log("live lab: ending session " + std::to_string(*session) +
          " failed: " + st.error().to_string());
  }

  // App (HTTP handler thread): a participant session ends; end its live part.
  std::optional<std::string> end_live_session(std::int64_t session_id, bool aborted) {
    std::lock_guard lock(mu);
    for (auto& [id, env] : envs) {
      if (env->session_id != session_id) continue;
      std::string code = env->completion_code;
      env->session_id.reset();
      env->completion_code.clear();
      env->worker->end_session(aborted ? "aborted" : "finished");
      return code;
    }
    return std::nullopt;
  }

  // Rank of `score` among the best scores of the study's other
  // participants (ties share the better rank).
  json standing(std::int64_t study_id, std::int64_t user_id, std::int64_t score) {
    std::lock_guard lock(reader_mu);
    auto rows = reader->sessions().leaderboard(study_id, 1000);
    if (!rows) return nullptr;
    std::int64_t better = 0, others = 0, own_best = score;
    for (const auto& [uid, best] : *rows) {
      if (uid == user_id) {
        own_best = std::max(own_best, best);
        continue;
      }
      ++others;
      if (best > score) ++better;
    }
    return {{"rank", better + 1}, {"participants", others + 1}, {"best_score", own_best}};
  }

  // Sends `message` to every spectator of the environment (the
  // participant's stream figures for the researcher's live views).
  void to_spectators(std::int64_t environment_id, const std::string& message);

  Result<std::shared_ptr<server::WsHandler>> open(const server::HttpRequest& req,
                                                  std::shared_ptr<server::WsChannel> channel);
  void detach(LiveHandler* handler, std::int64_t environment_id);
};

namespace {

// One WebSocket of a participant or spectator: a live::Session on the
// environment's worker. Runs on the connection's strand; the worker's
// callbacks only post to the channel.
class LiveHandler : public server::WsHandler, public std::enable_shared_from_this<LiveHandler> {
 public:
  LiveHandler(std::shared_ptr<LiveLab::Impl> lab, std::int64_t environment_id,
              std::int64_t session_id, std::weak_ptr<server::WsChannel> channel)
      : lab_(std::move(lab)),
        environment_id_(environment_id),
        session_id_(session_id),
        channel_(std::move(channel)) {}

  void bind(live::EnvironmentWorker& worker, live::SessionRole role,
            const std::optional<live::StreamLimits>& adapt = std::nullopt) {
    live::SessionOptions so;
    so.role = role;
    so.clock = nullptr;  // command rate limits are about wall time, not the session clock
    std::weak_ptr<server::WsChannel> ch = channel_;
    const bool spectator = role == live::SessionRole::kSpectator;
    auto camera = std::make_shared<std::atomic<int>>(0);
    camera_ = camera;
    std::lock_guard lock(mu_);
    worker_ = &worker;
    if (adapt && !spectator) {
      // the participant's connection drives the renderer's caps
      stream_.emplace(*adapt);
      worker.set_stream_caps(stream_->target_fps(), stream_->quality());
    }
    session_ = std::make_unique<live::Session>(
        worker, so,
        [ch](const std::string& msg) {
          auto c = ch.lock();
          if (!c) return;
          c->send_text(msg);
          if (is_type(msg, "session_end")) c->close(server::kWsCloseSessionEnded, "session ended");
        },
        [ch, camera, spectator](live::FrameKind kind, int cam, std::uint32_t) {
          // wake the writer for clouds and for the camera this client reads
          // (spectators choose theirs freely; the participant's feed is one)
          if (kind == live::FrameKind::kCameraJpeg && !spectator && cam != camera->load()) return;
          if (auto c = ch.lock()) c->wake();
        });
  }

  void on_text(std::string_view message) override {
    std::vector<std::string> replies;
    std::string stream_event;
    {
      std::lock_guard lock(mu_);
      if (!session_) return;
      replies = session_->handle_text(message);
      if (camera_) camera_->store(static_cast<int>(session_->camera()));
      if (stream_) {
        const double now = now_ms();
        for (const live::Session::FrameAck& a : session_->take_frame_acks())
          stream_->on_acked(
              a.clouds ? live::StreamController::cloud_key(a.seq) : frame_key(a.camera, a.seq),
              now);
        stream_event = update_stream_locked(now);
      }
    }
    send_stream_event(stream_event);
    if (auto c = channel_.lock())
      for (auto& r : replies) c->send_text(std::move(r));
    // a newly selected camera may already have a frame waiting
    if (auto c = channel_.lock()) c->wake();
  }

  void on_binary(std::size_t bytes) override {
    live::ProtocolError e;
    e.error = make_error("wrong_type",
                         "binary messages are not accepted (" + std::to_string(bytes) +
                             " bytes); send JSON text commands",
                         "message");
    if (auto c = channel_.lock()) c->send_text(live::error_message(e));
  }

  std::shared_ptr<const std::vector<std::uint8_t>> next_binary() override {
    std::lock_guard lock(mu_);
    writing_camera_ = false;
    if (!session_) return nullptr;
    if (!stream_) {
      // spectators (and participants without adaptation): clouds first
      // (they change rarely and matter), then the newest camera frame
      if (auto clouds = next_clouds_locked()) return clouds;
      return next_camera_locked(0);
    }
    // the participant: camera frames first (they answer commands), within
    // the controller's window; the newest object clouds when no camera
    // frame is on its way, inside the same window and the clouds' share of
    // the link, thinned to what the link carries in kCloudLinkMs. Each
    // waits in its own slot of the worker (latest-wins per stream), so
    // neither displaces the other; an ack wakes the writer again.
    const double now = now_ms();
    if (auto frame = next_camera_locked(now)) return frame;
    if (!stream_->may_send_cloud(now)) return nullptr;
    live::PublishedFrame clouds = session_->next_clouds(sent_clouds_);
    if (!clouds.bytes) return nullptr;
    sent_clouds_ = clouds.sequence;
    std::shared_ptr<const std::vector<std::uint8_t>> bytes = clouds.bytes;
    if (const std::size_t cap = stream_->cloud_byte_cap(); cap > 0 && bytes->size() > cap) {
      Result<std::vector<std::uint8_t>> thin = live::thin_cloud_frame(*bytes, cap);
      if (thin) bytes = std::make_shared<const std::vector<std::uint8_t>>(std::move(*thin));
    }
    stream_->on_cloud_sent(live::StreamController::cloud_key(clouds.sequence), bytes->size(), now);
    return bytes;
  }

  // mu_ held: the newest object clouds not sent yet (no adaptation), or null.
  std::shared_ptr<const std::vector<std::uint8_t>> next_clouds_locked() {
    live::PublishedFrame clouds = session_->next_clouds(sent_clouds_);
    if (!clouds.bytes) return nullptr;
    sent_clouds_ = clouds.sequence;
    return clouds.bytes;
  }

  // mu_ held: the newest frame of the selected camera not sent yet, within
  // the controller's window when there is one (now = its time), or null.
  std::shared_ptr<const std::vector<std::uint8_t>> next_camera_locked(double now) {
    // frame sequences count per camera: remember the last one sent of each,
    // so a newly selected camera's first frame is never taken for one
    // already sent of another camera with the same number
    const sim::CameraId camera = session_->camera();
    const auto cam = static_cast<std::size_t>(camera);
    live::PublishedFrame frame = session_->next_camera_frame(sent_frames_.at(cam));
    if (!frame.bytes) return nullptr;
    if (stream_) {
      // at most the controller's window of frames unacknowledged; the
      // newest waits in the worker's slot
      if (!stream_->may_send(now)) return nullptr;
      const std::uint32_t last = sent_frames_.at(cam);
      const std::uint32_t gap = last > 0 && frame.sequence > last ? frame.sequence - last - 1 : 0;
      stream_->on_sent(frame_key(camera, frame.sequence), frame.bytes->size(), gap, now);
      writing_camera_ = true;
    }
    sent_frames_.at(cam) = frame.sequence;
    return frame.bytes;
  }

  void on_binary_written(std::size_t bytes, double) override {
    std::string stream_event;
    {
      std::lock_guard lock(mu_);
      if (!session_ || !stream_) return;
      const double now = now_ms();
      if (writing_camera_) stream_->on_written(bytes, now);
      writing_camera_ = false;
      stream_event = update_stream_locked(now);
    }
    send_stream_event(stream_event);
  }

  void on_close() override { lab_->detach(this, environment_id_); }

  static std::uint64_t frame_key(sim::CameraId camera, std::uint32_t seq) {
    return live::StreamController::camera_key(static_cast<int>(camera), seq);
  }
  static double now_ms() {
    return std::chrono::duration<double, std::milli>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }

  // mu_ held: closes a decision period when one is due (new caps for the
  // renderer) and returns the `stream` event when one is due (at most one
  // a second), else "".
  std::string update_stream_locked(double now) {
    if (stream_->update(now) && worker_)
      worker_->set_stream_caps(stream_->target_fps(), stream_->quality());
    if (now - last_stream_event_ms_ < kStreamEventMs) return {};
    last_stream_event_ms_ = now;
    const live::StreamStats st = stream_->stats();
    auto round1 = [](double x) { return std::round(x * 10) / 10; };
    return live::event_message("stream", lab_clock_ms(),
                               {{"session_id", session_id_},
                                {"fps", round1(st.delivered_fps)},
                                {"kbps", std::round(st.bitrate_kbps)},
                                {"quality", st.quality},
                                {"target_fps", st.target_fps},
                                {"delay_ms", std::round(st.delay_ms)},
                                {"link_kbps", std::round(st.link_kbps)},
                                {"grade", std::string(live::to_string(st.grade))},
                                {"acks", st.acks}});
  }
  void send_stream_event(const std::string& event) {
    if (event.empty()) return;
    if (auto c = channel_.lock()) c->send_text(event);
    lab_->to_spectators(environment_id_, event);
  }
  std::int64_t lab_clock_ms() const;

  // Drops the live session (the lab stops or a newer connection took over).
  void release() {
    std::lock_guard lock(mu_);
    session_.reset();
  }
  std::int64_t session_id() const { return session_id_; }
  std::weak_ptr<server::WsChannel> channel() const { return channel_; }

 private:
  std::shared_ptr<LiveLab::Impl> lab_;
  std::int64_t environment_id_;
  std::int64_t session_id_;
  std::weak_ptr<server::WsChannel> channel_;
  std::mutex mu_;
  std::unique_ptr<live::Session> session_;
  std::shared_ptr<std::atomic<int>> camera_;
  live::EnvironmentWorker* worker_ = nullptr;     // outlives session_
  std::optional<live::StreamController> stream_;  // the participant's adaptation
  bool writing_camera_ = false;                   // the write in progress is a camera frame
  static constexpr double kStreamEventMs = 1000;
  double last_stream_event_ms_ = -1e18;
  std::uint32_t sent_clouds_ = 0;
  std::array<std::uint32_t, live::kCameraCount> sent_frames_{};  // per sim::CameraId
};

std::int64_t LiveHandler::lab_clock_ms() const {
  return lab_->clock->now_ms();
}

}  // namespace

void LiveLab::Impl::to_spectators(std::int64_t environment_id, const std::string& message) {
  std::vector<std::shared_ptr<server::WsChannel>> channels;
  {
    std::lock_guard lock(mu);
    auto it = envs.find(environment_id);
    if (it == envs.end()) return;
    for (const auto& w : it->second->spectators)
      if (auto s = w.lock())
        if (auto c = s->channel().lock()) channels.push_back(std::move(c));
  }
  for (auto& c : channels) c->send_text(message);
}

void LiveLab::Impl::detach(LiveHandler* handler, std::int64_t environment_id) {
  {
    std::lock_guard lock(mu);
    auto it = envs.find(environment_id);
    if (it != envs.end()) {
      Env& env = *it->second;
      auto& sp = env.spectators;
      sp.erase(std::remove_if(sp.begin(), sp.end(),
                              [handler](const std::weak_ptr<LiveHandler>& w) {
                                auto s = w.lock();
                                return !s || s.get() == handler;
                              }),
               sp.end());
      if (auto p = env.participant.lock(); p && p.get() == handler) env.participant.reset();
    }
  }
  handler->release();
}

Result<std::shared_ptr<server::WsHandler>> LiveLab::Impl::open(
    const server::HttpRequest& req, std::shared_ptr<server::WsChannel> channel) {
  auto who = app.authenticate_upgrade(req);
  if (!who) return who.error();
  Status bad = ok_status();
  const auto watch = query_id(req, "watch", bad);
  const auto watch_env = query_id(req, "environment", bad);
  const auto session_q = query_id(req, "session", bad);
  if (!bad) return bad.error();
  const std::int64_t now = clock->now_ms();

  if (watch || watch_env) {
    // a researcher watching read-only
    if (who->role != "researcher" && who->role != "admin")
      return make_error("forbidden", "only researchers may watch live sessions", "watch");
    std::int64_t env_id = watch_env.value_or(0);
    std::int64_t session_id = 0;
    if (watch) {
      std::lock_guard lock(reader_mu);
      auto s = reader->sessions().get(*watch);
      if (!s) return s.error();
      if (s->status != storage::SessionStatus::active)
        return make_error("session_ended", "session " + std::to_string(*watch) + " has ended",
                          "watch");
      env_id = s->environment_id;
      session_id = s->id;
    }
    std::lock_guard lock(mu);
    auto env = ensure_env_locked(env_id);
    if (!env) return env.error();
    auto& sp = (*env)->spectators;
    sp.erase(std::remove_if(sp.begin(), sp.end(), [](auto& w) { return w.expired(); }), sp.end());
    if (static_cast<int>(sp.size()) >= opt.max_spectators)
      return make_error("busy",
                        "environment " + std::to_string(env_id) + " has " +
                            std::to_string(opt.max_spectators) + " spectators already",
                        "watch");
    auto handler = std::make_shared<LiveHandler>(shared_from_this(), env_id, session_id, channel);
    handler->bind(*(*env)->worker, live::SessionRole::kSpectator);
    sp.push_back(handler);
    json hello = {{"type", "watching"},
                  {"protocol", live::kProtocolVersion},
                  {"environment_id", env_id},
                  {"session_id", (*env)->session_id ? json(*(*env)->session_id) : json(nullptr)},
                  {"t_ms", now}};
    channel->send_text(hello.dump());
    (*env)->worker->send_current_state(text_to(channel));
    return std::shared_ptr<server::WsHandler>(handler);
  }

  // a participant: their active session
  storage::ParticipantSession session;
  storage::FeedbackLevel feedback = storage::FeedbackLevel::none;
  std::optional<std::string> scene_state;
  std::int64_t scene_version = 0;
  live::StreamLimits stream_limits = opt.stream_limits;
  {
    std::lock_guard lock(reader_mu);
    auto list = reader->sessions().list_by_user(who->user_id);
    if (!list) return list.error();
    std::optional<storage::ParticipantSession> found;
    for (const auto& s : *list) {
      if (s.status != storage::SessionStatus::active) continue;
      if (session_q && s.id != *session_q) continue;
      if (!found || s.id > found->id) found = s;
    }
    if (!found)
      return make_error(
          "not_found",
          session_q ? "session " + std::to_string(*session_q) + " is not an active session of yours"
                    : "no active session: enter the study first "
                      "(POST /api/studies/{id}/enter)",
          session_q ? "session" : "");
    session = *found;
    auto cond = reader->studies().get_condition(session.condition_id);
    if (!cond) return cond.error();
    feedback = cond->feedback;
    auto env = reader->environments().get(session.environment_id);
    if (!env) return env.error();
    scene_state = env->scene_state_json;
    scene_version = env->scene_version;
    // the study's limits of the participant's stream, within the server's
    if (opt.stream_adapt) {
      auto study = reader->studies().get_study(session.study_id);
      if (!study) return study.error();
      stream_limits = live::within_study(opt.stream_limits, study_stream_limits(*study));
    }
  }
  auto deadline = app.participant_session_deadline(session.id);
  if (!deadline) return deadline.error();
  if (now >= *deadline) {
    (void)app.finish_participant_session(session.id, new_completion_code(), false);
    return make_error("session_ended", "your session's time is over", "session");
  }

  std::shared_ptr<LiveHandler> replaced;
  std::shared_ptr<LiveHandler> handler;
  {
    std::lock_guard lock(mu);
    auto env_r = ensure_env_locked(session.environment_id);
    if (!env_r) return env_r.error();
    Env& env = **env_r;
    if (env.session_id && *env.session_id != session.id)
      return make_error("conflict",
                        "environment " + std::to_string(session.environment_id) +
                            " is in use by another participant",
                        "environment_id");
    handler = std::make_shared<LiveHandler>(shared_from_this(), session.environment_id, session.id,
                                            channel);
    handler->bind(
        *env.worker, live::SessionRole::kParticipant,
        opt.stream_adapt ? std::optional<live::StreamLimits>(stream_limits) : std::nullopt);
    replaced = env.participant.lock();
    env.participant = handler;
    if (!env.session_id) {
      live::SessionInfo info;
      info.session_id = session.id;
      info.user_id = session.user_id;
      info.condition_id = session.condition_id;
      info.feedback = feedback;
      info.rules_seed = static_cast<std::uint64_t>(session.id) * 0x9E3779B97F4A7C15ull + 1;
      if (env.first_session) {
        info.scene_state_json = scene_state;
        info.scene_state_version = scene_version;
      }
      info.ends_at_ms = *deadline;
      info.completion_code = new_completion_code();
      if (feedback != storage::FeedbackLevel::none) {
        std::weak_ptr<Impl> weak = weak_from_this();
        const std::int64_t study_id = session.study_id, user_id = session.user_id;
        info.final_standing = [weak, study_id, user_id](std::int64_t score) -> json {
          auto self = weak.lock();
          if (!self) return nullptr;
          return self->standing(study_id, user_id, score);
        };
      }
      env.first_session = false;
      env.session_id = session.id;
      env.completion_code = info.completion_code;
      env.worker->begin_session(std::move(info));
    } else {
      // reconnection: tell the page where it is
      const live::WorkerSnapshot snap = env.worker->snapshot();
      json resume = {{"type", "session_start"},
                     {"protocol", live::kProtocolVersion},
                     {"session_id", session.id},
                     {"environment_id", session.environment_id},
                     {"feedback", std::string(storage::to_string(feedback))},
                     {"ends_at_ms", *deadline},
                     {"resumed", true},
                     {"t_ms", now}};
      channel->send_text(resume.dump());
      if (feedback != storage::FeedbackLevel::none) {
        json score = {{"type", "score"}, {"score", snap.score}, {"delta", 0}, {"t_ms", now}};
        channel->send_text(score.dump());
      }
      env.worker->send_current_state(text_to(channel));
    }
  }
  if (replaced) {
    if (auto c = replaced->channel().lock())
      c->close(server::kWsCloseReplaced, "a newer connection took over this session");
    replaced->release();
  }
  return std::shared_ptr<server::WsHandler>(handler);
}

// ---- LiveLab --------------------------------------------------------------------------

LiveLab::LiveLab(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}

LiveLab::~LiveLab() {
  stop();
}

Result<std::unique_ptr<LiveLab>> LiveLab::start(server::App& app, LiveLabOptions options) {
  if (options.db_path.empty())
    return make_error("invalid_argument", "db_path is required", "db_path");
  if (!(options.sim_speed >= 0 && options.sim_speed <= 50))
    return make_error("invalid_argument", "sim_speed must be in 0..50", "sim_speed");
  if (options.max_spectators < 0 || options.max_spectators > 64)
    return make_error("invalid_argument", "max_spectators must be in 0..64", "max_spectators");
  if (options.command_queue < 1 || options.command_queue > 4096)
    return make_error("invalid_argument", "command_queue must be in 1..4096", "command_queue");
  if (Status st = live::validate(options.stream_limits); !st) return st.error();
  if (options.time_remaining_interval_ms < 1000)
    return make_error("invalid_argument", "time_remaining_interval_ms must be >= 1000",
                      "time_remaining_interval_ms");
  auto impl = std::make_shared<Impl>(app, std::move(options));
  storage::SqliteOptions so;
  so.sync = impl->opt.db_sync_full ? storage::SyncMode::full : storage::SyncMode::normal;
  auto reader =
      storage::open_store(impl->opt.db_path, storage::StoreOptions{.sqlite = so, .pg = {}});
  if (!reader) return reader.error();
  impl->reader = std::move(*reader);
  auto wstore =
      storage::open_store(impl->opt.db_path, storage::StoreOptions{.sqlite = so, .pg = {}});
  if (!wstore) return wstore.error();
  impl->writer = std::make_unique<storage::DbWriter>(std::move(*wstore));
  impl->control = std::thread([raw = impl.get()] {
    set_thread_name("lab-control");
    raw->run_control();
  });

  std::weak_ptr<Impl> weak = impl;
  app.set_live_session_ender(
      [weak](std::int64_t session_id, bool aborted) -> std::optional<std::string> {
        if (auto self = weak.lock()) return self->end_live_session(session_id, aborted);
        return std::nullopt;
      });
  app.set_object_services(object_services());
  std::unique_ptr<LiveLab> lab(new LiveLab(impl));
  if (impl->opt.start_all) {
    std::vector<std::int64_t> ids;
    {
      std::lock_guard lock(impl->reader_mu);
      auto list = impl->reader->environments().list();
      if (!list) return list.error();
      for (const auto& e : *list) ids.push_back(e.id);
    }
    // an environment that cannot run here (e.g. an object set of another
    // tool) is reported and stays off; the others serve
    for (std::int64_t id : ids) {
      std::lock_guard lock(impl->mu);
      auto env = impl->ensure_env_locked(id);
      if (!env)
        impl->log("live lab: environment " + std::to_string(id) +
                  " not started: " + env.error().to_string());
    }
  }
  return lab;
}

server::WsEndpoint LiveLab::endpoint() {
  std::weak_ptr<Impl> weak = impl_;
  return [weak](const server::HttpRequest& req, std::shared_ptr<server::WsChannel> channel)
             -> Result<std::shared_ptr<server::WsHandler>> {
    auto self = weak.lock();
    if (!self) return make_error("unavailable", "the live lab has stopped", "");
    return self->open(req, std::move(channel));
  };
}

Result<live::EnvironmentWorker*> LiveLab::worker(std::int64_t environment_id) {
  std::lock_guard lock(impl_->mu);
  auto env = impl_->ensure_env_locked(environment_id);
  if (!env) return env.error();
  return (*env)->worker.get();
}

std::vector<live::ResponseTiming> LiveLab::take_response_timings() {
  std::lock_guard lock(impl_->mu);
  std::vector<live::ResponseTiming> out;
  for (const auto& [id, env] : impl_->envs)
    if (env->worker) {
      std::vector<live::ResponseTiming> t = env->worker->take_response_timings();
      out.insert(out.end(), t.begin(), t.end());
    }
  return out;
}

std::vector<EnvironmentLiveStatus> LiveLab::status() const {
  std::lock_guard lock(impl_->mu);
  std::vector<EnvironmentLiveStatus> out;
  for (const auto& [id, env] : impl_->envs) {
    EnvironmentLiveStatus s;
    s.environment_id = id;
    s.running = env->worker != nullptr;
    s.session_id = env->session_id;
    s.participant_connected = !env->participant.expired();
    for (const auto& w : env->spectators) s.spectators += w.expired() ? 0 : 1;
    if (env->worker) {
      const live::WorkerSnapshot snap = env->worker->snapshot();
      s.frames_rendered = snap.frames_rendered;
      s.sim_time = snap.sim_time;
    }
    out.push_back(s);
  }
  return out;
}

void LiveLab::stop() {
  Impl& l = *impl_;
  std::map<std::int64_t, std::unique_ptr<Impl::Env>> envs;
  std::vector<std::pair<std::int64_t, std::string>> bound;
  {
    std::lock_guard lock(l.mu);
    if (l.stopped) return;
    l.stopped = true;
    envs.swap(l.envs);
  }
  for (auto& [id, env] : envs) {
    // connections lose their live session before the worker goes away
    std::vector<std::shared_ptr<LiveHandler>> handlers;
    if (auto p = env->participant.lock()) handlers.push_back(p);
    for (auto& w : env->spectators)
      if (auto s = w.lock()) handlers.push_back(s);
    for (auto& h : handlers) {
      if (auto c = h->channel().lock()) c->close(server::kWsCloseGoingAway, "server stopping");
      h->release();
    }
    if (env->session_id) {
      bound.emplace_back(*env->session_id, env->completion_code);
      env->worker->end_session("server_stopped");
    }
    env->worker->remove_listener(env->lab_listener);
    env->worker->stop();
  }
  envs.clear();  // joins the worker threads
  {
    std::lock_guard lock(l.control_mu);
    l.control_stop = true;
  }
  l.control_cv.notify_all();
  if (l.control.joinable()) l.control.join();
  // the sessions that were live end now, with the code their page showed
  for (const auto& [session_id, code] : bound)
    (void)l.app.finish_participant_session(session_id, code, false);
  if (l.writer) l.writer->stop();
}

Result<std::shared_ptr<LiveLab>> attach_live_lab(server::App& app, server::HttpServer& server,
                                                 LiveLabOptions options) {
  auto lab = LiveLab::start(app, std::move(options));
  if (!lab) return lab.error();
  std::shared_ptr<LiveLab> shared(std::move(*lab));
  server.set_websocket_endpoint("/ws", shared->endpoint());
  return shared;
}

}  // namespace grasplab::lab
