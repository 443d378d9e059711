#include "grasplab/bots/bot.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "grasplab/bots/lab_api.hpp"
#include "grasplab/bots/motion.hpp"
#include "grasplab/bots/ws_client.hpp"
#include "grasplab/core/eigen.hpp"
#include "grasplab/live/binary_frames.hpp"
#include "json_get.hpp"

namespace grasplab::bots {

using json = nlohmann::json;
using Steady = std::chrono::steady_clock;

std::string_view to_string(Profile p) {
  switch (p) {
    case Profile::kExpert:
      return "expert";
    case Profile::kAverage:
      return "average";
    case Profile::kNovice:
      return "novice";
  }
  return "average";
}

Result<Profile> parse_profile(std::string_view s) {
  if (s == "expert") return Profile::kExpert;
  if (s == "average") return Profile::kAverage;
  if (s == "novice") return Profile::kNovice;
  return make_error("invalid_argument", "profile must be expert, average or novice", "profile");
}

ProfileParams profile_params(Profile p) {
  ProfileParams q;
  switch (p) {
    case Profile::kExpert:
      q.aim_sigma_xy = 0.002;
      q.aim_sigma_z = 0.002;
      q.aim_sigma_yaw = 0.03;
      q.speed = 0.45;
      q.hesitation_min = 0.0;
      q.hesitation_max = 0.2;
      q.retries = 2;
      q.candidate_choices = 1;
      q.label_error_rate = 0.0;
      q.placement_error_rate = 0.0;
      q.placement_sigma = 0.01;
      break;
    case Profile::kAverage:
      q.aim_sigma_xy = 0.009;
      q.aim_sigma_z = 0.006;
      q.aim_sigma_yaw = 0.15;
      q.speed = 0.32;
      q.hesitation_min = 0.1;
      q.hesitation_max = 0.8;
      q.idle_probability = 0.05;
      q.idle_min = 3;
      q.idle_max = 8;
      q.retries = 1;
      q.candidate_choices = 2;
      q.label_error_rate = 0.08;
      q.placement_error_rate = 0.10;
      q.placement_sigma = 0.03;
      break;
    case Profile::kNovice:
      q.aim_sigma_xy = 0.035;
      q.aim_sigma_z = 0.015;
      q.aim_sigma_yaw = 0.60;
      q.speed = 0.22;
      q.hesitation_min = 0.3;
      q.hesitation_max = 1.5;
      q.idle_probability = 0.12;
      q.idle_min = 4;
      q.idle_max = 22;
      q.retries = 0;
      q.candidate_choices = 4;
      q.label_error_rate = 0.20;
      q.placement_error_rate = 0.25;
      q.placement_sigma = 0.05;
      break;
  }
  return q;
}

namespace {

constexpr double kWorkspaceMin[3] = {-0.3, -1.2, 0.3};
constexpr double kWorkspaceMax[3] = {1.4, 1.2, 2.0};
constexpr double kCommandRateHz = 15.0;  // marker updates per second while dragging
constexpr std::size_t kMaxErrorSamples = 8;

// Frame bookkeeping shared with the WebSocket thread (on_binary).
struct FrameWatch {
  std::mutex mu;
  std::uint64_t frames = 0, clouds = 0, decode_errors = 0;
  std::uint64_t last_version = 0;
  Steady::time_point last_frame_at{};
  bool probe_armed = false;
  std::uint64_t probe_version = 0;
  Steady::time_point probe_sent{};
  std::vector<double> latency_ms;
  std::uint64_t moving_frames = 0;
  double moving_seconds = 0;

  void on_binary(std::span<const std::uint8_t> data, Steady::time_point at) {
    Result<live::FrameHeader> h = live::decode_frame_header(data);
    std::lock_guard lock(mu);
    if (!h) {
      ++decode_errors;
      return;
    }
    if (h->kind == live::FrameKind::kObjectClouds) {
      ++clouds;
      return;
    }
    ++frames;
    if (frames > 1) {
      const double gap = std::chrono::duration<double>(at - last_frame_at).count();
      // frames closer than 0.25 s apart belong to one stretch of a changing scene
      if (gap < 0.25) {
        moving_seconds += gap;
        ++moving_frames;
      }
    }
    last_frame_at = at;
    last_version = std::max(last_version, h->scene_version);
    if (probe_armed && h->scene_version > probe_version) {
      probe_armed = false;
      if (latency_ms.size() < 100'000)
        latency_ms.push_back(std::chrono::duration<double, std::milli>(at - probe_sent).count());
    }
  }
};

struct ArmState {
  bool known = false;
  Eigen::Isometry3d tool = Eigen::Isometry3d::Identity();
  bool moving = false, closed = false;
  Steady::time_point updated{};
};

struct TaskEvent {
  std::uint64_t seq = 0;
  std::string type;
  json body;
};

Eigen::Isometry3d pose_from_json(const json& p) {
  const json& pos = jget(p, "position");
  const json& ori = jget(p, "orientation");
  Pose pose;
  pose.position = {jnum(pos, "x"), jnum(pos, "y"), jnum(pos, "z")};
  pose.orientation = {jnum(ori, "w", 1), jnum(ori, "x"), jnum(ori, "y"), jnum(ori, "z")};
  const double n =
      std::sqrt(pose.orientation.w * pose.orientation.w + pose.orientation.x * pose.orientation.x +
                pose.orientation.y * pose.orientation.y + pose.orientation.z * pose.orientation.z);
  if (!(n > 1e-9)) pose.orientation = {1, 0, 0, 0};
  return to_isometry(pose);
}

Eigen::Isometry3d clamp_to_workspace(Eigen::Isometry3d t) {
  for (int i = 0; i < 3; ++i)
    t.translation()[i] =
        std::clamp(t.translation()[i], kWorkspaceMin[i] + 1e-3, kWorkspaceMax[i] - 1e-3);
  return t;
}

json target_command(const std::string& arm, const Eigen::Isometry3d& t) {
  const Eigen::Quaterniond q(t.linear());
  return {{"type", "set_gripper_target"},
          {"arm", arm},
          {"position",
           {{"x", t.translation().x()}, {"y", t.translation().y()}, {"z", t.translation().z()}}},
          {"orientation", {{"w", q.w()}, {"x", q.x()}, {"y", q.y()}, {"z", q.z()}}}};
}

// One bot's live session.
class LiveBot {
 public:
  LiveBot(const BotOptions& opt, WsClient& ws, FrameWatch& watch, BotCounters& c)
      : opt_(opt),
        ws_(ws),
        watch_(watch),
        c_(c),
        prof_(profile_params(opt.profile)),
        rng_(opt.seed * 0x9E3779B97F4A7C15ULL + 17) {
    if (opt.label_error_rate >= 0) prof_.label_error_rate = std::min(1.0, opt.label_error_rate);
    deadline_ = Steady::now() + wall_seconds(std::max(1.0, opt.max_session_s));
  }

  void run() {
    if (!pump_until([&] { return started_; }, 15.0)) {
      if (!ended_) c_.end_reason = "no session_start";
      return;
    }
    session_t0_ = Steady::now();
    if (opt_.camera_fps > 0) {
      (void)request({{"type", "select_camera"},
                     {"camera", "head"},
                     {"fps", std::clamp(opt_.camera_fps, 1, 30)},
                     {"quality", std::clamp(opt_.camera_quality, 10, 95)}});
    }
    (void)request({{"type", "instructions"}, {"visible", false}});
    // the arms' resting poses from the first state event
    pump_until([&] { return arms_[0].known && arms_[1].known; }, 10.0);
    for (int a = 0; a < 2; ++a) {
      home_[a] = arms_[a].tool;
      target_[a] = arms_[a].tool;
    }
    if (opt_.mode == BotMode::kSweep) {
      sweep_loop();
    } else {
      task_loop();
    }
  }

  void finish() {
    c_.session_seconds =
        started_ ? std::chrono::duration<double>(Steady::now() - session_t0_).count() : 0;
  }

 private:
  // ---- messages ---------------------------------------------------------
  bool alive() const {
    return !ended_ && ws_.is_open() && Steady::now() < deadline_ &&
           !(opt_.stop && opt_.stop->load());
  }

  void handle_text(const std::string& text) {
    json j = json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object()) {
      note_error("undecodable text message");
      return;
    }
    const std::string type = jstr(j, "type");
    if (type == "ack" || type == "error") {
      const std::int64_t id = jint(j, "id", -1);
      if (id >= 0) replies_[id] = std::move(j);
      return;
    }
    if (type == "state") {
      sim_time_ = jnum(j, "sim_time", sim_time_);
      const json& arms = jget(j, "arms");
      if (arms.is_array())
        for (const json& a : arms) {
          const int k = jstr(a, "arm") == "left" ? 0 : 1;
          arms_[k].known = true;
          arms_[k].tool = pose_from_json(jget(a, "tool_pose"));
          arms_[k].moving = jbool(a, "moving");
          arms_[k].closed = jbool(a, "closed");
          arms_[k].updated = Steady::now();
        }
      ++state_seq_;
      return;
    }
    if (type == "session_start") {
      started_ = true;
      return;
    }
    if (type == "pickup_succeeded") ++c_.pickups_ok;
    if (type == "pickup_failed") ++c_.pickups_failed;
    if (type == "placement_succeeded") ++c_.placements_ok;
    if (type == "placement_failed") ++c_.placements_failed;
    if (type == "score") c_.score = jint(j, "score", c_.score);
    if (type == "session_end") {
      ended_ = true;
      c_.end_reason = jstr(j, "reason", "ended");
      c_.completion_code = jstr(j, "completion_code");
      if (jget(j, "score").is_number_integer()) c_.score = jint(j, "score");
    }
    if (events_.size() > 512) events_.pop_front();
    events_.push_back({++event_seq_, type, std::move(j)});
  }

  void handle(WsMessage& m) {
    if (!m.binary) {
      handle_text(m.text);
      return;
    }
    Result<live::FrameHeader> h = live::decode_frame_header(m.data);
    if (!h) {
      note_error("undecodable binary frame: " + h.error().to_string());
      return;
    }
    if (h->kind == live::FrameKind::kObjectClouds) {
      Result<std::vector<live::FrameObject>> objs = live::decode_cloud_frame(m.data);
      if (!objs) {
        note_error("undecodable cloud frame: " + objs.error().to_string());
        return;
      }
      clouds_ = std::move(*objs);
      ++clouds_seq_;
      clouds_at_ = m.received;
      return;
    }
    if (!live::decode_camera_frame(m.data)) note_error("undecodable camera frame");
  }

  void trace(const std::string& what) {
    if (!opt_.verbose || !opt_.log) return;
    char t[32];
    std::snprintf(t, sizeof t, "%6.1fs ",
                  std::chrono::duration<double>(Steady::now() - session_t0_).count());
    opt_.log((opt_.name.empty() ? std::string("bot") : opt_.name) + ": " + t + what);
  }

  void note_error(const std::string& what) {
    ++c_.protocol_errors;
    if (c_.error_samples.size() < kMaxErrorSamples) c_.error_samples.push_back(what);
  }

  // Reads messages until pred() or timeout (s, wall) or the session is over.
  template <class Pred>
  bool pump_until(Pred pred, double timeout_s) {
    const auto until = Steady::now() + wall_seconds(timeout_s);
    for (int guard = 0; guard < 1'000'000; ++guard) {
      if (pred()) return true;
      if (!alive() || Steady::now() >= until) return pred();
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(until - Steady::now());
      std::optional<WsMessage> m =
          ws_.next(static_cast<int>(std::clamp<long>(left.count(), 1, 50)));
      if (m) handle(*m);
    }
    return pred();
  }
  void pause(double seconds) {
    pump_until([] { return false; }, std::max(0.0, seconds));
  }
  void hesitate() {
    std::uniform_real_distribution<double> u(prof_.hesitation_min,
                                             std::max(prof_.hesitation_min, prof_.hesitation_max));
    pause(u(rng_));
  }

  // Sends a command and waits for its reply; retries rate_limited/busy.
  std::optional<json> request(json cmd, double timeout_s = 5.0) {
    for (int attempt = 0; attempt < 6 && alive(); ++attempt) {
      const std::int64_t id = ++next_id_;
      cmd["id"] = id;
      ++c_.commands;
      if (!ws_.send_text(cmd.dump())) return std::nullopt;
      if (!pump_until([&] { return replies_.count(id) > 0; }, timeout_s)) return std::nullopt;
      json r = std::move(replies_[id]);
      replies_.erase(id);
      if (jstr(r, "type") == "error") {
        const std::string code = jstr(r, "code");
        if (code == "rate_limited" || code == "busy") {
          ++(code == "busy" ? c_.busy : c_.rate_limited);
          pause(0.1 * (attempt + 1));
          continue;
        }
        note_error(jstr(r, "op") + ": " + code + " " + jstr(r, "message"));
      }
      return r;
    }
    return std::nullopt;
  }

  // ---- hands ---------------------------------------------------------------
  static int arm_index(const std::string& arm) { return arm == "left" ? 0 : 1; }

  // Sends one marker pose; returns whether the ack said reachable.
  bool set_target(const std::string& arm, const Eigen::Isometry3d& pose) {
    const Eigen::Isometry3d t = clamp_to_workspace(pose);
    target_[arm_index(arm)] = t;
    last_motion_at_ = Steady::now();
    std::optional<json> r = request(target_command(arm, t));
    return r && jstr(*r, "type") == "ack" && jbool(*r, "reachable", true);
  }

  // Drags the marker from its last target to `to` at the profile's speed;
  // returns whether the final pose was reachable.
  bool drag(const std::string& arm, const Eigen::Isometry3d& to, double speed_scale = 1.0,
            bool settle = true) {
    const double speed = std::max(0.03, prof_.speed * speed_scale);
    const double step = speed / kCommandRateHz;
    const std::vector<Eigen::Isometry3d> path =
        marker_path(target_[arm_index(arm)], clamp_to_workspace(to), step, 0.35, 150);
    bool reachable = true;
    auto tick = Steady::now();
    arm_probe_if_still();
    for (const Eigen::Isometry3d& p : path) {
      if (!alive()) return false;
      reachable = set_target(arm, p);
      tick += std::chrono::microseconds(static_cast<long>(1e6 / kCommandRateHz));
      const double wait = std::chrono::duration<double>(tick - Steady::now()).count();
      if (wait > 0) pause(wait);
    }
    if (settle) wait_still(arm);
    return reachable;
  }

  // A latency probe for the next command when the camera has been quiet
  // (the scene at rest): the first frame with a newer scene version shows it.
  void arm_probe_if_still() {
    if (opt_.camera_fps <= 0) return;
    std::lock_guard lock(watch_.mu);
    if (watch_.frames == 0 || watch_.probe_armed) return;
    if (Steady::now() - watch_.last_frame_at < std::chrono::milliseconds(300)) return;
    watch_.probe_armed = true;
    watch_.probe_version = watch_.last_version;
    watch_.probe_sent = Steady::now();
  }

  // Waits until a state event after now shows the arm at rest (bounded).
  void wait_still(const std::string& arm, double timeout_s = 4.0) {
    const int k = arm_index(arm);
    const auto t0 = Steady::now();
    pump_until(
        [&] {
          if (arms_[k].updated > t0 + std::chrono::milliseconds(100) && !arms_[k].moving)
            return true;
          // no change reported for a while and the last report was at rest
          return !arms_[k].moving &&
                 Steady::now() - std::max(t0, arms_[k].updated) > std::chrono::milliseconds(350);
        },
        timeout_s);
  }

  // Waits until `dt` simulated seconds passed (heartbeats carry sim_time).
  void wait_sim(double dt) {
    std::optional<json> r = request({{"type", "heartbeat"}});
    if (!r) return;
    const double t0 = jnum(*r, "sim_time", sim_time_);
    const auto wall_limit = Steady::now() + wall_seconds(dt * 20 + 2);
    for (int i = 0; i < 400 && alive() && Steady::now() < wall_limit; ++i) {
      pause(std::min(0.1, std::max(0.02, dt / 4)));
      r = request({{"type", "heartbeat"}});
      if (!r || jnum(*r, "sim_time", 0) >= t0 + dt) return;
    }
  }

  bool gripper(const std::string& arm, bool close) {
    last_motion_at_ = Steady::now();
    std::optional<json> r =
        request({{"type", "gripper"}, {"arm", arm}, {"action", close ? "close" : "open"}});
    return r && jstr(*r, "type") == "ack";
  }

  // The first event of one of `types` after sequence `after` (bounded).
  std::optional<TaskEvent> wait_event(const std::set<std::string>& types, std::uint64_t after,
                                      double timeout_s) {
    std::optional<TaskEvent> found;
    pump_until(
        [&] {
          for (const TaskEvent& e : events_)
            if (e.seq > after && types.count(e.type)) {
              found = e;
              return true;
            }
          return false;
        },
        timeout_s);
    return found;
  }

  // ---- the task loop -------------------------------------------------------
  void task_loop() {
    std::vector<Eigen::Vector3d> given_up, moved_from;
    for (int task = 0; task < 10'000 && alive(); ++task) {
      // bounded in work: the attempts, or four times as many task turns (a
      // bot that keeps finding nothing reachable stops too)
      if (opt_.max_attempts > 0 &&
          (c_.attempts >= opt_.max_attempts || task >= 4 * opt_.max_attempts)) {
        trace("attempts done");
        break;
      }
      std::uniform_real_distribution<double> u(0.0, 1.0);
      if (u(rng_) < prof_.idle_probability) {
        std::uniform_real_distribution<double> idle(prof_.idle_min, prof_.idle_max);
        pause(idle(rng_));
      }
      // fresh clouds: published once the scene settled after the last move
      const bool fresh =
          pump_until([&] { return clouds_seq_ > 0 && clouds_at_ > last_motion_at_; }, 2.5);
      // a fresh view shows where things are now; an old one still shows
      // objects the bot has since moved: a person would not reach for those
      if (fresh) moved_from.clear();
      if (!fresh) {
        std::uint64_t v = 0;
        {
          std::lock_guard lock(watch_.mu);
          v = watch_.last_version;
        }
        trace("no fresh clouds, using the last (arms moving: " + std::to_string(arms_[0].moving) +
              "/" + std::to_string(arms_[1].moving) + ", closed " +
              std::to_string(arms_[0].closed) + "/" + std::to_string(arms_[1].closed) +
              ", scene version " + std::to_string(v) + ")");
      } else {
        trace("fresh clouds");
      }
      if (!alive()) break;
      std::vector<SeenObject> objects = seen_objects(clouds_);
      std::erase_if(objects, [&](const SeenObject& o) {
        for (const Eigen::Vector3d& g : given_up)
          if ((g - o.centroid).head<2>().norm() < 0.04) return true;
        for (const Eigen::Vector3d& g : moved_from)
          if ((g - o.centroid).head<2>().norm() < 0.04) return true;
        return false;
      });
      if (objects.empty()) {
        if (!given_up.empty()) given_up.erase(given_up.begin());  // look again later
        pause(1.0);
        continue;
      }
      std::uniform_int_distribution<std::size_t> pick(0, objects.size() - 1);
      const SeenObject& object = objects[pick(rng_)];
      trace("object at (" + std::to_string(object.centroid.x()) + ", " +
            std::to_string(object.centroid.y()) + "), " +
            std::to_string(object.cloud.points.size()) + " points, of " +
            std::to_string(objects.size()) + " seen");
      hesitate();
      const Eigen::Vector3d picked_at = object.centroid;
      const int outcome = pick_up(object);
      if (outcome > 0) moved_from.push_back(picked_at);
      if (outcome < 0) {
        given_up.push_back(object.centroid);
        if (given_up.size() > 8) given_up.erase(given_up.begin());
      }
      retreat_home();
    }
  }

  // Tries to pick up and place one object. 1 = picked (and placed or
  // tried), -1 = gave up on it, 0 = session over.
  int pick_up(const SeenObject& object) {
    Result<std::vector<GraspCandidate>> planned = plan_candidates(object);
    if (!planned) return -1;
    std::vector<GraspCandidate> cands = std::move(*planned);
    int failures = 0;
    std::size_t next = 0;
    for (int tries = 0; tries < 6 && next < cands.size() && alive(); ++tries) {
      // a participant picks among the few grasps that look best
      const std::size_t span = std::min<std::size_t>(
          static_cast<std::size_t>(prof_.candidate_choices), cands.size() - next);
      std::uniform_int_distribution<std::size_t> choose(0, span - 1);
      const std::size_t k = next + choose(rng_);
      std::swap(cands[next], cands[k]);
      const GraspCandidate& c = cands[next++];
      const int r = attempt(c, object);
      if (r == 1) return 1;
      if (r == 0) return 0;
      if (r == -2) {
        ++failures;  // closed on nothing or dropped it
        if (failures > prof_.retries) return -1;
        // the failed grasp may have pushed the object: without a newer view
        // of the table a retry would aim at where it was
        if (!pump_until([&] { return clouds_at_ > last_motion_at_; }, 1.5)) return -1;
        hesitate();
      }
      // r == -1: unreachable, try the next candidate
    }
    return -1;
  }

  // One grasp attempt. 1 picked, -1 unreachable, -2 failed pickup, 0 over.
  int attempt(const GraspCandidate& c, const SeenObject& object) {
    const std::string& arm = c.arm;
    trace("attempt: " + c.kind + " grasp, tilt " + std::to_string(c.tilt) + ", width " +
          std::to_string(c.width) + ", " + arm + " arm");
    Eigen::Isometry3d grasp =
        perturb_grasp(c.grasp, prof_.aim_sigma_xy, prof_.aim_sigma_z, prof_.aim_sigma_yaw, rng_);
    // keep the fingertips above the table top
    grasp.translation().z() = std::max(grasp.translation().z(), kTableTopZ + 0.012);
    Eigen::Isometry3d pre = grasp;
    pre.translation() -= grasp.linear().col(0) * c.approach_distance;
    Eigen::Isometry3d above = pre;
    above.translation().z() = std::max(pre.translation().z(), kTableTopZ + 0.30);
    gripper(arm, false);
    if (!drag(arm, above, 1.5, false)) {
      trace("above unreachable");
      ++c_.unreachable;
      return alive() ? -1 : 0;
    }
    if (!drag(arm, pre)) {
      trace("pre-grasp unreachable");
      ++c_.unreachable;
      return alive() ? -1 : 0;
    }
    hesitate();
    const bool reach = drag(arm, grasp, 0.5);
    if (!alive()) return 0;
    if (!reach) {
      trace("grasp unreachable");
      ++c_.unreachable;
      drag(arm, above, 1.3);
      return -1;
    }
    const std::uint64_t mark = event_seq_;
    ++c_.attempts;
    gripper(arm, true);
    wait_sim(0.8);
    Eigen::Isometry3d up = grasp;
    up.translation().z() += 0.15;
    drag(arm, up, 0.7);
    trace("closed and lifted");
    std::optional<TaskEvent> e =
        wait_event({"pickup_succeeded", "pickup_failed", "session_end"}, mark, 4.0);
    trace(e ? e->type : std::string("no pickup event"));
    if (!e || e->type != "pickup_succeeded") {
      if (!alive()) return 0;
      gripper(arm, false);
      wait_sim(0.3);
      return -2;
    }
    // label prompt
    std::optional<TaskEvent> asked = wait_event({"label_requested", "session_end"}, mark, 5.0);
    if (!asked || asked->type != "label_requested") return alive() ? 1 : 0;
    hesitate();
    bool mistaken = false;
    const std::string label = choose_label(jstr(asked->body, "object", "object"),
                                           prof_.label_error_rate, rng_, &mistaken);
    const std::uint64_t before_label = event_seq_;
    std::optional<json> ack = request({{"type", "label"}, {"text", label}});
    if (ack && jstr(*ack, "type") == "ack") {
      ++c_.labels;
      if (mistaken) ++c_.labels_mistaken;
    }
    std::optional<TaskEvent> target =
        wait_event({"placement_target", "session_end"}, before_label, 5.0);
    trace("label '" + label + "'" + (target ? ", target " + target->body.dump() : ""));
    if (!target || target->type != "placement_target") return alive() ? 1 : 0;
    place(arm, grasp, object, static_cast<int>(jint(target->body, "section", 0)));
    return 1;
  }

  void place(const std::string& arm, const Eigen::Isometry3d& grasp, const SeenObject& object,
             int section) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> n(0.0, prof_.placement_sigma);
    int aim_section = section;
    if (u(rng_) < prof_.placement_error_rate) {
      std::uniform_int_distribution<int> other(0, kTableSections - 1);
      for (int i = 0; i < 8 && aim_section == section; ++i) aim_section = other(rng_);
    }
    const SectionBounds b = table_section_bounds(aim_section);
    Eigen::Vector2d spot = b.centre() + Eigen::Vector2d(n(rng_), n(rng_));
    // how high the fingers held the object above its bottom
    const double hold_height = std::max(0.0, grasp.translation().z() - object.min.z());
    const double release_z = kTableTopZ + hold_height + 0.02;
    Eigen::Isometry3d carry = target_[arm_index(arm)];
    carry.translation().z() = std::max(carry.translation().z(), kTableTopZ + hold_height + 0.15);
    hesitate();
    drag(arm, carry, 1.0, false);
    Eigen::Isometry3d over = carry;
    over.translation().x() = spot.x();
    over.translation().y() = spot.y();
    if (!drag(arm, over, 1.0)) {
      // out of the arm's reach: the section's corner nearest the arm's shoulder
      const double shoulder_y = arm == "left" ? 0.19 : -0.19;
      const double m = 0.04;
      spot = {std::clamp(0.0, b.x_min + m, b.x_max - m),
              std::clamp(shoulder_y, b.y_min + m, b.y_max - m)};
      over.translation().x() = spot.x();
      over.translation().y() = spot.y();
      const bool reach = drag(arm, over, 0.8);
      trace(std::string("placement spot unreachable, nearer corner ") +
            (reach ? "reachable" : "unreachable too"));
    }
    Eigen::Isometry3d down = over;
    down.translation().z() = release_z;
    drag(arm, down, 0.5);
    wait_sim(0.3);
    const std::uint64_t mark = event_seq_;
    gripper(arm, false);
    // lift the open gripper away at once: fingers still touching a released
    // object keep the lab from judging it at rest
    wait_sim(0.4);
    Eigen::Isometry3d away = target_[arm_index(arm)];
    away.translation().z() += 0.12;
    drag(arm, away, 1.0, false);
    std::optional<TaskEvent> placed =
        wait_event({"placement_succeeded", "placement_failed", "session_end"}, mark, 6.0);
    trace("released over (" + std::to_string(spot.x()) + ", " + std::to_string(spot.y()) +
          ") at z " + std::to_string(release_z) + ": " +
          (placed ? placed->body.dump() : std::string("no placement event")));
  }

  void retreat_home() {
    for (const char* arm : {"left", "right"}) {
      const int k = arm_index(arm);
      if ((target_[k].translation() - home_[k].translation()).norm() < 0.02) continue;
      if (arms_[k].closed) gripper(arm, false);
      Eigen::Isometry3d up = target_[k];
      up.translation().z() = std::max(up.translation().z(), kTableTopZ + 0.30);
      drag(arm, up, 1.5, false);
      drag(arm, home_[k], 1.8);
      trace(std::string(arm) + " arm home");
    }
  }

  // ---- load-test sweeps ----------------------------------------------------
  void sweep_loop() {
    const std::string arm = (opt_.seed % 2) ? "left" : "right";
    const int k = arm_index(arm);
    const double side = k == 0 ? 1.0 : -1.0;
    Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
    base.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
    base.translation() = Eigen::Vector3d(0.55, side * 0.25, kTableTopZ + 0.30);
    drag(arm, base, 2.0);
    double phase = 0;
    for (int cycle = 0; cycle < 100'000 && alive(); ++cycle) {
      // 1.5 s of continuous motion: the camera streams a changing scene
      auto tick = Steady::now();
      for (int i = 0; i < static_cast<int>(1.5 * kCommandRateHz) && alive(); ++i) {
        phase += 2 * M_PI / (2.0 * kCommandRateHz);  // one circle per 2 s
        Eigen::Isometry3d t = base;
        t.translation() += Eigen::Vector3d(0.08 * std::cos(phase), 0.08 * std::sin(phase), 0);
        set_target(arm, t);
        tick += std::chrono::microseconds(static_cast<long>(1e6 / kCommandRateHz));
        const double wait = std::chrono::duration<double>(tick - Steady::now()).count();
        if (wait > 0) pause(wait);
      }
      // rest until the camera stops sending (the scene is still), then probe
      pump_until(
          [&] {
            std::lock_guard lock(watch_.mu);
            return Steady::now() - watch_.last_frame_at > std::chrono::milliseconds(300);
          },
          4.0);
      if (!alive()) break;
      Eigen::Isometry3d t = target_[k];
      t.translation().z() += (cycle % 2 ? -0.04 : 0.04);
      {
        std::lock_guard lock(watch_.mu);
        watch_.probe_armed = true;
        watch_.probe_version = watch_.last_version;
        watch_.probe_sent = Steady::now();
      }
      set_target(arm, t);
      pump_until(
          [&] {
            std::lock_guard lock(watch_.mu);
            return !watch_.probe_armed;
          },
          2.0);
      std::lock_guard lock(watch_.mu);
      watch_.probe_armed = false;
    }
  }

  const BotOptions& opt_;
  WsClient& ws_;
  FrameWatch& watch_;
  BotCounters& c_;
  ProfileParams prof_;
  std::mt19937_64 rng_;
  Steady::time_point deadline_{}, session_t0_{};

  bool started_ = false, ended_ = false;
  std::int64_t next_id_ = 0;
  std::map<std::int64_t, json> replies_;
  std::deque<TaskEvent> events_;
  std::uint64_t event_seq_ = 0, state_seq_ = 0, clouds_seq_ = 0;
  std::vector<live::FrameObject> clouds_;
  Steady::time_point clouds_at_{}, last_motion_at_{};
  double sim_time_ = 0;
  ArmState arms_[2];
  Eigen::Isometry3d home_[2] = {Eigen::Isometry3d::Identity(), Eigen::Isometry3d::Identity()};
  Eigen::Isometry3d target_[2] = {Eigen::Isometry3d::Identity(), Eigen::Isometry3d::Identity()};
};

}  // namespace

BotReport run_bot(const BotOptions& opt) {
  BotReport rep;
  rep.name = opt.name;
  rep.profile = opt.profile;
  auto log = [&](const std::string& s) {
    if (opt.log) opt.log((opt.name.empty() ? std::string("bot") : opt.name) + ": " + s);
  };
  if (!is_loopback_host(opt.endpoint.host)) {
    rep.status = make_error("invalid_argument", "not a loopback address", "url");
    return rep;
  }
  LabApi api(opt.endpoint);
  std::int64_t study = opt.study_id;
  if (!opt.link_token.empty()) {
    Result<std::int64_t> s = api.enter_link(opt.link_token);
    if (!s) {
      rep.status = s.error();
      return rep;
    }
    study = *s;
  } else {
    if (opt.username.empty() || study <= 0) {
      rep.status = make_error("invalid_argument", "a link token, or a username and study id",
                              opt.username.empty() ? "username" : "study_id");
      return rep;
    }
    if (Status s = api.login(opt.username, opt.password); !s) {
      rep.status = s.error();
      return rep;
    }
  }
  rep.study_id = study;
  Result<EnteredSession> entered = api.join_study(study, opt.max_queue_wait_s, 0.5, opt.stop);
  if (!entered) {
    rep.status = entered.error();
    return rep;
  }
  rep.session_id = entered->session_id;
  rep.condition_id = entered->condition_id;
  rep.environment_id = entered->environment_id;
  rep.feedback = entered->feedback;
  rep.queue_wait_s = entered->queue_wait_s;
  BotOptions chosen = opt;
  if (opt.profile_for_condition) chosen.profile = opt.profile_for_condition(rep.condition_id);
  rep.profile = chosen.profile;
  log("session " + std::to_string(rep.session_id) + " in environment " +
      std::to_string(rep.environment_id) + " (" + rep.feedback + ", " +
      std::string(to_string(rep.profile)) + ")");

  auto watch = std::make_shared<FrameWatch>();
  WsOptions wo;
  wo.endpoint = opt.endpoint;
  wo.cookie = api.cookie_header();
  wo.on_binary = [watch](std::span<const std::uint8_t> d, SteadyTime at) {
    watch->on_binary(d, at);
  };
  Result<std::unique_ptr<WsClient>> ws = WsClient::connect(wo);
  if (!ws) {
    rep.status = ws.error();
    return rep;
  }
  {
    LiveBot bot(chosen, **ws, *watch, rep.counters);
    bot.run();
    bot.finish();
  }
  // a bot that stops before its session's end finishes it (frees the
  // environment for the next participant)
  if ((*ws)->is_open() && rep.counters.end_reason.empty()) {
    Result<ApiReply> f = api.call("POST", "/api/me/finish", {{"study_id", study}});
    if (f) rep.counters.completion_code = jstr(f->body, "completion_code");
  }
  // the server closes at the session's end; give it a moment
  for (int i = 0; i < 40 && (*ws)->is_open() && rep.counters.end_reason.size(); ++i)
    (void)(*ws)->next(50);
  rep.counters.close_code = (*ws)->close_code();
  if (rep.counters.end_reason.empty())
    rep.counters.end_reason = (*ws)->is_open() ? "bot stopped" : "connection closed";
  const WsCounters wc = (*ws)->counters();
  rep.counters.frames_dropped = wc.binary_dropped;
  rep.counters.bytes_in = wc.bytes_in;
  ws->reset();
  {
    std::lock_guard lock(watch->mu);
    rep.counters.frames = watch->frames;
    rep.counters.clouds = watch->clouds;
    rep.counters.latency_ms = watch->latency_ms;
    rep.counters.moving_frames = watch->moving_frames;
    rep.counters.moving_seconds = watch->moving_seconds;
    rep.counters.protocol_errors += static_cast<int>(watch->decode_errors);
  }
  log("done: " + std::to_string(rep.counters.pickups_ok) + " pickups, " +
      std::to_string(rep.counters.pickups_failed) + " failed, end " + rep.counters.end_reason);
  return rep;
}

}  // namespace grasplab::bots
