// The environment worker and sessions end to end: a real Environment
// (Bullet + OSMesa) on the worker thread, a real SQLite file, commands only
// through the protocol's text messages.
#include "grasplab/live/environment_worker.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "grasplab/core/eigen.hpp"
#include "grasplab/live/binary_frames.hpp"
#include "grasplab/live/session.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/sim/jpeg.hpp"
#include "grasplab/storage/sqlite_store.hpp"

namespace grasplab::live {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

constexpr std::uint64_t kSeed = 7;  // the sim tests pick the ball of this scene

// Collects every text message a session receives.
class Inbox {
 public:
  void push(const std::string& s) {
    std::lock_guard lock(m_);
    msgs_.push_back(json::parse(s));
    cv_.notify_all();
  }
  void push_all(const std::vector<std::string>& v) {
    for (const std::string& s : v) push(s);
  }
  // Waits for the first message (from index `from`) matching pred.
  std::optional<json> wait(const std::function<bool(const json&)>& pred,
                           std::chrono::milliseconds timeout = 120s, std::size_t from = 0) {
    std::unique_lock lock(m_);
    std::optional<json> found;
    cv_.wait_for(lock, timeout, [&] {
      for (std::size_t i = from; i < msgs_.size(); ++i)
        if (pred(msgs_[i])) {
          found = msgs_[i];
          return true;
        }
      return false;
    });
    return found;
  }
  std::optional<json> wait_type(const std::string& type, std::size_t from = 0,
                                std::chrono::milliseconds timeout = 120s) {
    return wait([&](const json& j) { return j["type"] == type; }, timeout, from);
  }
  std::optional<json> wait_reply(std::int64_t id) {
    return wait([&](const json& j) {
      return (j["type"] == "ack" || j["type"] == "error") && j.contains("id") && j["id"] == id;
    });
  }
  std::vector<json> all(const std::string& type) {
    std::lock_guard lock(m_);
    std::vector<json> out;
    for (const json& j : msgs_)
      if (j["type"] == type) out.push_back(j);
    return out;
  }
  std::size_t size() {
    std::lock_guard lock(m_);
    return msgs_.size();
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  std::vector<json> msgs_;
};

json pose_json(const Eigen::Isometry3d& t) {
  const Pose p = to_pose(t);
  return {{"position", {{"x", p.position.x}, {"y", p.position.y}, {"z", p.position.z}}},
          {"orientation",
           {{"w", p.orientation.w},
            {"x", p.orientation.x},
            {"y", p.orientation.y},
            {"z", p.orientation.z}}},
          {"frame", "base_link"}};
}

struct Database {
  std::filesystem::path dir;
  std::string path;
  std::int64_t user_id = 0, study_id = 0, condition_id = 0, environment_id = 0, session_id = 0;
  std::unique_ptr<storage::DbWriter> writer;

  explicit Database(FeedbackLevel level) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "grasplab_live_XXXXXX").string();
    dir = mkdtemp(tmpl.data());
    path = (dir / "lab.db").string();
    auto store = storage::open_sqlite_store(path);
    EXPECT_TRUE(store.ok());
    storage::Store& s = **store;
    user_id = s.users()
                  .create({std::nullopt, "participant1", storage::Role::participant, {}, false, 0})
                  ->id;
    study_id = s.studies().create_study({.name = "live test"})->id;
    condition_id = s.studies().create_condition({study_id, "c", level, "default"})->id;
    environment_id = s.environments().create({"env1", "default", 7, 0})->id;
    storage::NewParticipantSession ps{user_id, study_id, condition_id, environment_id,
                                      {},      {},       1000};
    session_id = s.sessions().start(ps)->id;
    writer = std::make_unique<storage::DbWriter>(std::move(*store));
  }
  ~Database() {
    writer.reset();
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
  std::unique_ptr<storage::Store> reader() {
    writer->flush();
    auto s = storage::open_sqlite_store(path);
    EXPECT_TRUE(s.ok());
    return std::move(*s);
  }
};

// Physics either as fast as the CPU allows (speed 0) or, for tests that
// assert a physical outcome, only when the test advances it (manual).
enum class Stepping { kFree, kManual };

WorkerOptions options(storage::DbWriter* writer, const Clock* clock, std::int64_t env_id,
                      Stepping stepping = Stepping::kFree) {
  WorkerOptions o;
  o.environment.seed = kSeed;
  o.environment_id = env_id;
  o.speed = 0;  // as fast as the CPU allows
  o.manual_stepping = stepping == Stepping::kManual;
  o.writer = writer;
  o.clock = clock;
  return o;
}

class LiveFixture {
 public:
  LiveFixture(FeedbackLevel level, std::uint64_t rules_seed, const Clock* clock,
              std::int64_t ends_at_ms = 0, Stepping stepping = Stepping::kFree)
      : db(level), manual(stepping == Stepping::kManual) {
    auto w = EnvironmentWorker::start(options(db.writer.get(), clock, db.environment_id, stepping));
    EXPECT_TRUE(w.ok()) << (w.ok() ? "" : w.error().to_string());
    worker = std::move(*w);
    SessionOptions so;
    so.clock = clock;
    session =
        std::make_unique<Session>(*worker, so, [this](const std::string& s) { inbox.push(s); });
    SessionInfo info;
    info.session_id = db.session_id;
    info.user_id = db.user_id;
    info.condition_id = db.condition_id;
    info.feedback = level;
    info.rules_seed = rules_seed;
    info.ends_at_ms = ends_at_ms;
    info.completion_code = "DONE-123";
    worker->begin_session(info);
    EXPECT_TRUE(inbox.wait_type("session_start").has_value());
  }

  // Sends one command and waits for its reply.
  json send(json cmd) {
    cmd["id"] = ++next_id;
    inbox.push_all(session->handle_text(cmd.dump()));
    std::optional<json> r = inbox.wait_reply(next_id);
    EXPECT_TRUE(r.has_value()) << cmd.dump();
    return r.value_or(json::object());
  }

  // Waits until the arm reached its target (and 0.2 s more), like the
  // grasp executor does.
  void settle(sim::Arm arm, double extra = 0.2) {
    worker->drain();
    const int a = static_cast<int>(arm);
    if (manual) {
      // at least 0.1 s, at most 4 s of simulated time, in 0.1 s steps
      for (int i = 0; i < 40; ++i) {
        advance(0.1);
        if (!worker->snapshot().arm_moving[a]) break;
      }
      advance(extra);
      return;
    }
    const double t0 = worker->snapshot().sim_time;
    for (int i = 0; i < 20000; ++i) {
      WorkerSnapshot s = worker->snapshot();
      if (s.sim_time > t0 + 0.1 && !s.arm_moving[a]) break;
      if (s.sim_time > t0 + 4.0) break;
      std::this_thread::sleep_for(1ms);
    }
    wait_sim(extra);
  }
  void wait_sim(double seconds) {
    if (manual) {
      advance(seconds);
      return;
    }
    const double t0 = worker->snapshot().sim_time;
    while (worker->snapshot().sim_time < t0 + seconds) std::this_thread::sleep_for(1ms);
  }

  // Manual stepping: steps the world by `seconds` of simulated time.
  void advance(double seconds) {
    Result<double> t = worker->advance(seconds);
    EXPECT_TRUE(t.ok()) << (t.ok() ? "" : t.error().to_string());
  }

  // Manual stepping: advances in 0.1 s steps until a message from `from`
  // matches (at most `max_sim` simulated seconds).
  std::optional<json> step_until(const std::function<bool(const json&)>& pred, double max_sim,
                                 std::size_t from = 0) {
    if (!manual) return inbox.wait(pred, 120s, from);
    for (double t = 0; t < max_sim; t += 0.1) {
      if (std::optional<json> m = inbox.wait(pred, 0ms, from)) return m;
      advance(0.1);
    }
    return inbox.wait(pred, 10s, from);  // a commit still on its way
  }

  json move(sim::Arm arm, const Eigen::Isometry3d& pose) {
    json c = pose_json(pose);
    c["type"] = "set_gripper_target";
    c["arm"] = std::string(sim::arm_name(arm));
    json r = send(c);
    EXPECT_EQ(r["type"], "ack") << r.dump();
    settle(arm);
    return r;
  }

  Database db;
  bool manual = false;
  Inbox inbox;  // outlives the worker (late replies land here)
  std::unique_ptr<EnvironmentWorker> worker;
  std::unique_ptr<Session> session;
  std::int64_t next_id = 0;
};

// A rules seed whose first placement target is `section`.
std::uint64_t seed_for_first_target(FeedbackLevel level, int section) {
  ManualClock c;
  for (std::uint64_t seed = 1; seed < 1000; ++seed) {
    StudyRules r(level, c, seed);
    sim::SimEvent e;
    e.type = sim::SimEventType::kPickupSucceeded;
    e.object = "ball";
    (void)r.on_sim_event(e);
    (void)r.on_label("x");
    if (r.placement_target() == section) return seed;
  }
  return 1;
}

TEST(EnvironmentWorker, HeadCameraFramesDecodeAndChangeAfterAGripperMove) {
  ManualClock clock;
  LiveFixture f(FeedbackLevel::score, 1, &clock, 0, Stepping::kManual);
  json r = f.send({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}, {"quality", 80}});
  ASSERT_EQ(r["type"], "ack") << r.dump();
  PublishedFrame first;
  for (int i = 0; i < 20000 && !first.bytes; ++i) {
    first = f.session->next_camera_frame(0);
    std::this_thread::sleep_for(1ms);
  }
  ASSERT_TRUE(first.bytes);
  Result<FrameHeader> h = decode_frame_header(*first.bytes);
  ASSERT_TRUE(h.ok());
  EXPECT_EQ(h->camera, 0);
  Result<std::span<const std::uint8_t>> jpeg = decode_camera_frame(*first.bytes);
  ASSERT_TRUE(jpeg.ok());
  Result<sim::DecodedImage> img0 = sim::decode_jpeg(*jpeg);
  ASSERT_TRUE(img0.ok()) << img0.error().to_string();
  EXPECT_EQ(img0->width, 640);
  EXPECT_EQ(img0->height, 480);
  // a camera is rendered only when the scene changed: never more frames
  // than scene versions
  const WorkerSnapshot a = f.worker->snapshot();
  f.wait_sim(1.0);
  const WorkerSnapshot b = f.worker->snapshot();
  EXPECT_LE(b.frames_rendered - a.frames_rendered, b.scene_version - a.scene_version);

  // move the right gripper over the table in front of the camera
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(0.55, -0.15, 0.95);
  json ack = f.move(sim::Arm::kRight, t);
  EXPECT_TRUE(ack.contains("reachable"));
  EXPECT_TRUE(f.inbox.wait_type("reachability").has_value());
  PublishedFrame later = f.session->next_camera_frame(first.sequence);
  ASSERT_TRUE(later.bytes);
  EXPECT_GT(later.sequence, first.sequence);
  Result<sim::DecodedImage> img1 = sim::decode_jpeg(*decode_camera_frame(*later.bytes));
  ASSERT_TRUE(img1.ok());
  EXPECT_LT(sim::psnr_rgb(img0->rgb, img1->rgb), 40.0);  // visibly different
  // the object clouds of the scene at session start (segmented off the
  // worker thread: they come a little later)
  PublishedFrame clouds;
  for (int i = 0; i < 20000 && !clouds.bytes; ++i) {
    clouds = f.session->next_clouds(0);
    if (!clouds.bytes) std::this_thread::sleep_for(1ms);
  }
  ASSERT_TRUE(clouds.bytes);
  Result<std::vector<FrameObject>> objs = decode_cloud_frame(*clouds.bytes);
  ASSERT_TRUE(objs.ok());
  EXPECT_GE(objs->size(), 5u);
}

// Grasp, label and place through commands only, in one condition.
void grasp_label_place(FeedbackLevel level) {
  // the plan comes from ground truth in a twin scene of the same seed
  sim::EnvironmentConfig cfg;
  cfg.seed = kSeed;
  auto twin = sim::Environment::create(cfg);
  ASSERT_TRUE(twin.ok());
  Result<sim::GraspPlan> plan = sim::top_down_grasp_for(**twin, "ball");
  ASSERT_TRUE(plan.ok());
  const sim::Arm arm = plan->arm;
  const int target = arm == sim::Arm::kRight ? 0 : 2;  // near row, the arm's own side
  const sim::TableGeometry table = (*twin)->config().table;
  twin->reset();

  // the world moves only when the script advances it, and idle timers do
  // not run: the outcome does not depend on how the machine schedules us
  ManualClock clock;
  LiveFixture f(level, seed_for_first_target(level, target), &clock, 0, Stepping::kManual);
  json r =
      f.send({{"type", "gripper"}, {"arm", std::string(sim::arm_name(arm))}, {"action", "open"}});
  ASSERT_EQ(r["type"], "ack");
  f.wait_sim(0.4);
  Eigen::Isometry3d pre = plan->grasp;
  pre.translation() -= plan->grasp.linear().col(0) * plan->approach_distance;
  Eigen::Isometry3d high = pre;
  high.translation().z() = std::max(pre.translation().z(), table.top_z + 0.35);
  f.move(arm, high);
  f.move(arm, pre);
  f.move(arm, plan->grasp);
  const std::size_t before_close = f.inbox.size();
  r = f.send({{"type", "gripper"}, {"arm", std::string(sim::arm_name(arm))}, {"action", "close"}});
  ASSERT_EQ(r["type"], "ack");
  f.wait_sim(1.0);
  // where the fingers closed on the ball: the arm's tool pose in the state
  // once the gripper is closed and the arm stands (base_link, m)
  const std::size_t arm_index = arm == sim::Arm::kLeft ? 0 : 1;
  std::optional<json> closed_state = f.inbox.wait(
      [arm_index](const json& j) {
        return j["type"] == "state" && j["arms"][arm_index]["closed"] == true &&
               j["arms"][arm_index]["moving"] == false;
      },
      60s, before_close);
  ASSERT_TRUE(closed_state.has_value());
  const json closed_at = (*closed_state)["arms"][arm_index]["tool_pose"]["position"];
  Eigen::Isometry3d up = plan->grasp;
  up.translation().z() += plan->lift_height;
  f.move(arm, up);

  std::optional<json> pickup = f.inbox.wait_type("pickup_succeeded");
  ASSERT_TRUE(pickup.has_value());
  EXPECT_EQ((*pickup)["object"], "ball");
  ASSERT_TRUE((*pickup)["demonstration_id"].is_number_integer()) << pickup->dump();
  const std::int64_t demo_id = (*pickup)["demonstration_id"];
  const bool scored = level != FeedbackLevel::none;
  if (scored) {
    // the first score event is the session-start 0; find the +100
    std::optional<json> plus =
        f.inbox.wait([](const json& j) { return j["type"] == "score" && j["delta"] == 100; });
    ASSERT_TRUE(plus.has_value());
    EXPECT_EQ((*plus)["score"], 100);
  }
  EXPECT_TRUE(f.inbox.wait_type("label_requested").has_value());
  if (level == FeedbackLevel::full) {
    std::optional<json> fb = f.inbox.wait_type("feedback");
    ASSERT_TRUE(fb.has_value());
    const std::string text = (*fb)["text"];
    EXPECT_NE(std::find(kSuccessPhrases.begin(), kSuccessPhrases.end(), text),
              kSuccessPhrases.end())
        << text;
  } else {
    EXPECT_TRUE(f.inbox.all("feedback").empty());  // no phrases without full feedback
  }

  // the stored demonstration: committed before we were told
  {
    auto store = f.db.reader();
    Result<storage::Demonstration> d = store->demonstrations().get(demo_id);
    ASSERT_TRUE(d.ok()) << d.error().to_string();
    EXPECT_GT(d->cloud.points.size(), 50u);
    EXPECT_EQ(d->summary.gripper_pose.frame, "base_link");
    // the grasp is the pose at which the gripper closed, within 1 cm, not
    // the lifted pose at which the pickup was detected (>= 5 cm higher)
    const auto& gp = d->summary.gripper_pose.position;
    EXPECT_LT(std::hypot(gp.x - closed_at["x"].get<double>(), gp.y - closed_at["y"].get<double>(),
                         gp.z - closed_at["z"].get<double>()),
              0.01)
        << "stored z " << gp.z << ", closed at z " << closed_at["z"].get<double>();
    EXPECT_EQ(d->summary.session_id, f.db.session_id);
    EXPECT_EQ(d->summary.condition_id, f.db.condition_id);
    EXPECT_EQ(d->left_finger.rows, 5);
    EXPECT_EQ(d->left_finger.cols, 3);
    // both fingers' arrays, as the simulator reported them at the success
    ASSERT_EQ(d->left_finger.values.size(), 15u);
    ASSERT_EQ(d->right_finger.values.size(), 15u);
    for (float v : d->left_finger.values) EXPECT_TRUE(std::isfinite(v) && v >= 0);
    for (float v : d->right_finger.values) EXPECT_TRUE(std::isfinite(v) && v >= 0);
    Result<sim::DecodedImage> img = sim::decode_jpeg(d->head_image_jpeg);
    EXPECT_TRUE(img.ok());
    Result<storage::GroundTruth> gt = store->demonstrations().ground_truth(demo_id);
    ASSERT_TRUE(gt.ok());
    EXPECT_EQ(gt->object_name, "ball");
    // the cloud is the ball's: its centroid lies near the true pose
    double cx = 0, cy = 0;
    for (const ColoredPoint& p : d->cloud.points) {
      cx += p.x;
      cy += p.y;
    }
    cx /= static_cast<double>(d->cloud.points.size());
    cy /= static_cast<double>(d->cloud.points.size());
    EXPECT_NEAR(cx, gt->object_pose.position.x, 0.05);
    EXPECT_NEAR(cy, gt->object_pose.position.y, 0.05);
    EXPECT_FALSE(d->summary.label.has_value());
  }

  // label -> placement target
  const std::size_t mark = f.inbox.size();
  r = f.send({{"type", "label"}, {"text", "hacky sack"}});
  ASSERT_EQ(r["type"], "ack") << r.dump();
  std::optional<json> tgt = f.inbox.wait_type("placement_target", mark);
  ASSERT_TRUE(tgt.has_value());
  ASSERT_EQ((*tgt)["section"], target);

  // carry it over the target section at the lift height, lower it until it
  // nearly touches the table and let go (a slanted path down drags the ball
  // along the table and out of the fingers)
  Eigen::Vector2d lo, hi;
  table.section_bounds(target, lo, hi);
  Eigen::Isometry3d above = up;
  above.translation().head<2>() = 0.5 * (lo + hi);
  f.move(arm, above);
  Eigen::Isometry3d over = above;
  over.translation().z() = table.top_z + 0.05;
  f.move(arm, over);
  f.wait_sim(2.0);
  r = f.send({{"type", "gripper"}, {"arm", std::string(sim::arm_name(arm))}, {"action", "open"}});
  ASSERT_EQ(r["type"], "ack");
  std::optional<json> placed = f.step_until(
      [](const json& j) {
        return j["type"] == "placement_succeeded" || j["type"] == "placement_failed";
      },
      20.0, mark);
  ASSERT_TRUE(placed.has_value());
  EXPECT_EQ((*placed)["type"], "placement_succeeded") << placed->dump();
  const std::int64_t expected = scored ? 150 : 0;
  if (scored) {
    std::optional<json> fifty =
        f.inbox.wait([](const json& j) { return j["type"] == "score" && j["delta"] == 50; });
    ASSERT_TRUE(fifty.has_value());
    EXPECT_EQ((*fifty)["score"], 150);
  }
  f.worker->drain();
  EXPECT_EQ(f.worker->snapshot().score, expected);
  if (!scored) {
    EXPECT_TRUE(f.inbox.all("score").empty());
  }

  auto store = f.db.reader();
  Result<storage::Demonstration> d = store->demonstrations().get(demo_id);
  ASSERT_TRUE(d.ok());
  ASSERT_TRUE(d->summary.label.has_value());
  EXPECT_EQ(*d->summary.label, "hacky sack");
  Result<storage::ParticipantSession> s = store->sessions().get(f.db.session_id);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->score, expected);
  EXPECT_EQ(s->measures.successful_pickups, 1);
  EXPECT_EQ(s->measures.successful_placements, 1);
  Result<std::vector<storage::Event>> log = store->events().list_session(f.db.session_id, 0, 1000);
  ASSERT_TRUE(log.ok());
  std::set<std::string> types;
  for (const storage::Event& e : *log) types.insert(e.type);
  // the event log keeps both poses of the pickup, named
  for (const storage::Event& e : *log) {
    if (e.type != "sim.pickup_succeeded") continue;
    const json p = json::parse(e.payload_json);
    ASSERT_TRUE(p.contains("grasp_pose") && p.contains("lift_pose")) << e.payload_json;
    EXPECT_NEAR(p["grasp_pose"]["position"]["z"].get<double>(), closed_at["z"].get<double>(), 0.01);
    EXPECT_GT(p["lift_pose"]["position"]["z"].get<double>(),
              p["grasp_pose"]["position"]["z"].get<double>() + 0.03);
  }
  for (const char* t : {"session_start", "command.set_gripper_target", "command.gripper",
                        "sim.pickup_succeeded", "pickup_succeeded", "label_requested",
                        "command.label", "placement_target", "placement_succeeded"})
    EXPECT_TRUE(types.count(t)) << t;
  EXPECT_EQ(types.count("score"), scored ? 1u : 0u);
}

TEST(EnvironmentWorker, ScriptedGraspStoresADemonstrationScoresAndPlaces) {
  grasp_label_place(FeedbackLevel::score);
}
TEST(EnvironmentWorker, ScriptedGraspWithFullFeedbackAddsPhrases) {
  grasp_label_place(FeedbackLevel::full);
}
TEST(EnvironmentWorker, ScriptedGraspWithoutFeedbackHasNoScore) {
  grasp_label_place(FeedbackLevel::none);
}

TEST(EnvironmentWorker, SlowConsumerKeepsOneFramePerCameraAndCommandsStillAnswer) {
  SystemClock clock;
  LiveFixture f(FeedbackLevel::none, 1, &clock);
  ASSERT_EQ(f.send({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}})["type"], "ack");
  // hold on to the first frame, then never read again while the robot moves
  PublishedFrame first;
  for (int i = 0; i < 20000 && !first.bytes; ++i) {
    first = f.worker->latest_frame(sim::CameraId::kHead);
    std::this_thread::sleep_for(1ms);
  }
  ASSERT_TRUE(first.bytes);
  for (int k = 0; k < 6; ++k) {
    json r = f.send({{"type", "head"}, {"pan_steps", k % 2 ? 2 : -2}, {"tilt_steps", 0}});
    EXPECT_EQ(r["type"], "ack");
    f.wait_sim(0.3);
  }
  const WorkerSnapshot s = f.worker->snapshot();
  EXPECT_GE(s.frames_rendered, 3u);
  PublishedFrame now = f.worker->latest_frame(sim::CameraId::kHead);
  EXPECT_GT(now.sequence, first.sequence);
  // the worker no longer holds the old frame: only we do
  EXPECT_EQ(first.bytes.use_count(), 1);
  // and the slot holds exactly the latest one
  EXPECT_EQ(now.sequence, f.worker->latest_frame(sim::CameraId::kHead).sequence);
  // unsubscribed cameras are never rendered
  EXPECT_FALSE(f.worker->latest_frame(sim::CameraId::kLeftForearm).bytes);
}

TEST(EnvironmentWorker, AFullCommandQueueAnswersBusyAndEveryAcceptedCommandIsAnswered) {
  SystemClock clock;
  WorkerOptions o = options(nullptr, &clock, 0);
  o.queue_capacity = 2;
  o.speed = 0.05;  // slow turns: the queue fills
  o.chunk_seconds = 0.05;
  auto w = EnvironmentWorker::start(o);
  ASSERT_TRUE(w.ok());
  Inbox inbox;
  SessionOptions so;
  so.clock = &clock;
  Session s(**w, so, [&](const std::string& m) { inbox.push(m); });
  SessionInfo info;
  info.feedback = FeedbackLevel::score;
  (*w)->begin_session(info);
  ASSERT_TRUE(inbox.wait_type("session_start").has_value());
  int busy = 0, accepted = 0, heartbeats = 0;
  for (int i = 1; i <= 20; ++i) {
    std::vector<std::string> now =
        s.handle_text(json{{"type", "instructions"}, {"id", i}, {"visible", true}}.dump());
    if (now.empty()) {
      ++accepted;
      continue;
    }
    json e = json::parse(now[0]);
    EXPECT_EQ(e["code"], "busy");
    EXPECT_EQ(e["op"], "instructions");
    EXPECT_EQ(e["id"], i);
    ++busy;
    // with the queue full, a heartbeat is still answered, at once, from
    // the environment's latest state (regression: heartbeats were queued)
    std::vector<std::string> hb =
        s.handle_text(json{{"type", "heartbeat"}, {"id", 1000 + i}}.dump());
    ASSERT_EQ(hb.size(), 1u);
    json a = json::parse(hb[0]);
    EXPECT_EQ(a["type"], "ack") << a.dump();
    EXPECT_EQ(a["op"], "heartbeat");
    EXPECT_EQ(a["id"], 1000 + i);
    EXPECT_TRUE(a["sim_time"].is_number());
    EXPECT_TRUE(a["server_time_ms"].is_number_integer());
    ++heartbeats;
  }
  EXPECT_GT(busy, 0);
  EXPECT_EQ(heartbeats, busy);
  EXPECT_GE(accepted, 2);
  (*w)->drain();
  EXPECT_EQ(static_cast<int>(inbox.all("ack").size()), accepted);
  EXPECT_EQ((*w)->snapshot().commands_busy, static_cast<std::uint64_t>(busy));
}

TEST(Session, SpectatorsCannotCommandAndFloodsAreRateLimited) {
  ManualClock clock;
  WorkerOptions o = options(nullptr, &clock, 0);
  auto w = EnvironmentWorker::start(o);
  ASSERT_TRUE(w.ok());
  Inbox pin, sin;
  SessionOptions po;
  po.clock = &clock;
  Session participant(**w, po, [&](const std::string& m) { pin.push(m); });
  SessionOptions so = po;
  so.role = SessionRole::kSpectator;
  Session spectator(**w, so, [&](const std::string& m) { sin.push(m); });
  SessionInfo info;
  info.feedback = FeedbackLevel::full;
  (*w)->begin_session(info);
  ASSERT_TRUE(sin.wait_type("session_start").has_value());  // spectators see events

  std::vector<std::string> r =
      spectator.handle_text(R"({"type":"gripper","id":5,"arm":"left","action":"close"})");
  ASSERT_EQ(r.size(), 1u);
  json e = json::parse(r[0]);
  EXPECT_EQ(e["code"], "read_only");
  EXPECT_EQ(e["op"], "gripper");
  EXPECT_EQ(e["id"], 5);
  r = spectator.handle_text(R"({"type":"heartbeat","id":6})");
  ASSERT_EQ(r.size(), 1u);  // answered at once, not through the queue
  EXPECT_EQ(json::parse(r[0])["type"], "ack");
  EXPECT_EQ(json::parse(r[0])["id"], 6);

  // bad input does not end anything
  r = participant.handle_text(
      R"({"type":"set_gripper_target","id":8,"arm":"left",)"
      R"("position":{"x":5,"y":0,"z":1},"orientation":{"w":1,"x":0,"y":0,"z":0}})");
  EXPECT_TRUE(r.empty());  // valid syntax: the environment judges the workspace
  std::optional<json> ws = pin.wait_reply(8);
  ASSERT_TRUE(ws.has_value());
  EXPECT_EQ((*ws)["type"], "error");
  EXPECT_EQ((*ws)["field"], "position.x");
  EXPECT_EQ((*ws)["code"], "out_of_range");  // docs/protocol.md §2: outside the workspace
  r = participant.handle_text("{oops");
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(json::parse(r[0])["code"], "bad_json");

  // a flood at one instant: the burst passes, the rest is rate limited
  int limited = 0;
  for (int i = 100; i < 400; ++i) {
    std::vector<std::string> out = participant.handle_text(
        json{{"type", "instructions"}, {"id", i}, {"visible", true}}.dump());
    for (const std::string& m : out) {
      json j = json::parse(m);
      if (j["code"] == "rate_limited") {
        ++limited;
        EXPECT_EQ(j["id"], i);
      }
    }
  }
  EXPECT_GT(limited, 100);
  (*w)->drain();  // commands past the bounded queue were answered busy
  clock.advance_ms(2000);
  r = participant.handle_text(R"({"type":"heartbeat","id":999})");
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(json::parse(r[0])["type"], "ack") << r[0];
}

TEST(EnvironmentWorker, IdlePhrasesAndSlotEndWithTheManualClock) {
  ManualClock clock;
  LiveFixture f(FeedbackLevel::full, 1, &clock, clock.now_ms() + 60'000);
  EXPECT_TRUE(f.inbox.wait_type("time_remaining").has_value());
  clock.advance_ms(20'000);
  std::optional<json> idle = f.inbox.wait_type("idle");
  ASSERT_TRUE(idle.has_value());
  EXPECT_EQ((*idle)["idle_ms"], 20'000);
  std::optional<json> fb = f.inbox.wait_type("feedback");
  ASSERT_TRUE(fb.has_value());
  const std::string text = (*fb)["text"];
  EXPECT_TRUE(text == kIdleFirstPhrases[0] || text == kIdleFirstPhrases[1]) << text;
  clock.advance_ms(10'000);
  ASSERT_TRUE(f.inbox
                  .wait([](const json& j) {
                    return j["type"] == "feedback" && j["text"] == kIdleSecondPhrase;
                  })
                  .has_value());
  // the slot ends: final message, session closed in the database, scene saved
  clock.advance_ms(30'001);
  std::optional<json> end = f.inbox.wait_type("session_end");
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ((*end)["reason"], "slot_ended");
  EXPECT_EQ((*end)["score"], 0);
  EXPECT_EQ((*end)["completion_code"], "DONE-123");
  EXPECT_TRUE(f.session->ended());
  f.worker->drain();
  // commands after the end are refused with an error, not a crash
  json r = f.send({{"type", "gripper"}, {"arm", "left"}, {"action", "close"}});
  EXPECT_EQ(r["type"], "error");
  EXPECT_EQ(r["code"], "invalid_state");
  auto store = f.db.reader();
  Result<storage::ParticipantSession> s = store->sessions().get(f.db.session_id);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->status, storage::SessionStatus::completed);
  ASSERT_TRUE(s->completion_code.has_value());
  EXPECT_EQ(*s->completion_code, "DONE-123");
  Result<storage::Environment> env = store->environments().get(f.db.environment_id);
  ASSERT_TRUE(env.ok());
  EXPECT_EQ(env->scene_version, 1);
  ASSERT_TRUE(env->scene_state_json.has_value());
  EXPECT_NE(env->scene_state_json->find("ball"), std::string::npos);
}

}  // namespace
}  // namespace grasplab::live
