// The live lab end to end: a real LabServer (App + Beast HTTP/WebSocket +
// environment workers with real Bullet and OSMesa) on 127.0.0.1, a real
// SQLite file, a manual clock for slot ends and idle timers, and WebSocket
// clients that speak the public protocol only.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "../server/test_server.hpp"
#include "../storage/pg_test_cluster.hpp"
#include "../support/object_files.hpp"
#include "grasplab/core/eigen.hpp"
#include "grasplab/core/pcd.hpp"
#include "grasplab/lab/lab_server.hpp"
#include "grasplab/live/binary_frames.hpp"
#include "grasplab/live/environment_worker.hpp"
#include "grasplab/live/study_rules.hpp"
#include "grasplab/server/app.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/sim/jpeg.hpp"
#include "grasplab/storage/pg_store.hpp"
#include "grasplab/storage/sqlite_store.hpp"
#include "grasplab/trials/object_intake.hpp"
#include "ws_test_client.hpp"

namespace grasplab::lab {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using server::testing::ApiClient;
using server::testing::Reply;
using testing::WsTestClient;
using namespace std::chrono_literals;

constexpr std::int64_t kSeed = 7;  // environment seed: the twin scene below matches it

std::string temp_dir() {
  static int n = 0;
  fs::path p = fs::temp_directory_path() /
               ("grasplab_lab_" + std::to_string(::getpid()) + "_" + std::to_string(n++));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

struct Participant {
  std::unique_ptr<ApiClient> http;
  std::string cookie;
  std::int64_t session_id = 0;
  std::int64_t environment_id = 0;
  std::string queue_status;  // after joining the queue: assigned | waiting
};

// A LabServer with a researcher, a study of one condition per test and
// environments; participants enter through one-time links.
class Lab {
 public:
  // manual: the workers step physics only when the test advances them
  // (tests that assert a physical outcome)
  // db: a PostgreSQL URL, or "" for a SQLite file in a temporary directory
  explicit Lab(double sim_speed = 0, bool manual = false, const std::string& db = "")
      : dir_(temp_dir()) {
    db_path = db.empty() ? dir_ + "/lab.db" : db;
    auto id = server::create_user_in_db(db_path, "researcher", "r@example.org", "researcher",
                                        "correct horse battery", server::KdfStrength::min);
    EXPECT_TRUE(id.ok());
    LabServerOptions o;
    o.db_path = db_path;
    o.clock = &clock;
    o.sim_speed = sim_speed;
    o.manual_stepping = manual;
    auto s = LabServer::start(o);
    EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error().to_string());
    server = std::move(*s);
    researcher = std::make_unique<ApiClient>(server->port());
    EXPECT_EQ(researcher->login("researcher", "correct horse battery").status, 200);
  }
  ~Lab() {
    server.reset();
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  std::string origin() const { return "http://127.0.0.1:" + std::to_string(server->port()); }

  std::int64_t add_environment(const std::string& name, std::int64_t seed = kSeed) {
    Reply r = researcher->post("/api/environments", json{{"name", name}, {"seed", seed}});
    EXPECT_EQ(r.status, 201) << r.body;
    return r.j()["environment"]["id"];
  }

  // A study with exactly one condition of the given feedback level.
  std::int64_t add_study(const std::string& feedback, int session_length_s = 600) {
    Reply r = researcher->post("/api/studies", json{{"name", "study " + feedback},
                                                    {"status", "active"},
                                                    {"anonymous_allowed", true},
                                                    {"repeatable", true},
                                                    {"default_conditions", false},
                                                    {"session_length_s", session_length_s}});
    EXPECT_EQ(r.status, 201) << r.body;
    const std::int64_t id = r.j()["study"]["id"];
    r = researcher->post("/api/studies/" + std::to_string(id) + "/conditions",
                         json{{"name", feedback}, {"feedback", feedback}});
    EXPECT_EQ(r.status, 201) << r.body;
    return id;
  }

  // A participant through a one-time link, entered into the study.
  Participant enter(std::int64_t study_id, int expect_status = 201) {
    Reply r =
        researcher->post("/api/studies/" + std::to_string(study_id) + "/links", json{{"count", 1}});
    EXPECT_EQ(r.status, 201) << r.body;
    const std::string token = r.j()["links"][0]["token"];
    Participant p;
    p.http = std::make_unique<ApiClient>(server->port());
    r = p.http->post("/api/participant/enter", json{{"token", token}});
    EXPECT_EQ(r.status, 201) << r.body;
    p.http->csrf = r.j().value("csrf_token", "");
    p.cookie = "grasplab_session=" + p.http->http.cookies()["grasplab_session"];
    // link participants come in through the walk-in queue: a free
    // environment is handed over at once
    r = p.http->post("/api/studies/" + std::to_string(study_id) + "/queue", json::object());
    EXPECT_EQ(r.status, 201) << r.body;
    p.queue_status = r.j()["queue"].value("status", "");
    r = p.http->post("/api/studies/" + std::to_string(study_id) + "/enter", json::object());
    EXPECT_EQ(r.status, expect_status) << r.body;
    if (r.status == 201) {
      p.session_id = r.j()["session"]["id"];
      p.environment_id = r.j()["session"]["environment_id"];
    }
    return p;
  }

  std::unique_ptr<WsTestClient> connect(const std::string& cookie,
                                        const std::string& target = "/ws", int* status = nullptr,
                                        bool read = true) {
    WsTestClient::Options o;
    o.target = target;
    o.cookie = cookie;
    o.origin = origin();
    o.read = read;
    int st = 0;
    std::string err;
    auto c = WsTestClient::connect(server->port(), o, &st, &err);
    if (status) *status = st;
    if (!c) std::fprintf(stderr, "upgrade refused: %d %s\n", st, err.c_str());
    return c;
  }

  std::unique_ptr<storage::Store> db() {
    auto s = storage::open_store(db_path);
    EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error().to_string());
    return std::move(*s);
  }

  ManualClock clock;
  std::string db_path;
  std::unique_ptr<LabServer> server;
  std::unique_ptr<ApiClient> researcher;

 private:
  std::string dir_;
};

json pose_json(const Eigen::Isometry3d& pose) {
  const Pose p = to_pose(pose, "base_link");
  return {{"position", {{"x", p.position.x}, {"y", p.position.y}, {"z", p.position.z}}},
          {"orientation",
           {{"w", p.orientation.w},
            {"x", p.orientation.x},
            {"y", p.orientation.y},
            {"z", p.orientation.z}}}};
}

// Simulated time, from a heartbeat's ack.
double sim_time(WsTestClient& ws) {
  auto r = ws.request({{"type", "heartbeat"}});
  return r ? r->value("sim_time", 0.0) : -1.0;
}

// Waits until `seconds` of simulated time passed; with a manual-stepping
// worker (`stepper`), steps them.
void wait_sim(WsTestClient& ws, double seconds, live::EnvironmentWorker* stepper = nullptr) {
  if (stepper) {
    Result<double> t = stepper->advance(seconds);
    EXPECT_TRUE(t.ok()) << (t.ok() ? "" : t.error().to_string());
    return;
  }
  const double t0 = sim_time(ws);
  // heartbeats count against the command rate limit (60/s): ask every 20 ms
  for (int i = 0; i < 3000 && sim_time(ws) < t0 + seconds; ++i) std::this_thread::sleep_for(20ms);
}

json move(WsTestClient& ws, sim::Arm arm, const Eigen::Isometry3d& pose, double seconds,
          live::EnvironmentWorker* stepper = nullptr) {
  json c = pose_json(pose);
  c["type"] = "set_gripper_target";
  c["arm"] = std::string(sim::arm_name(arm));
  auto r = ws.request(c);
  EXPECT_TRUE(r.has_value());
  if (r) {
    EXPECT_EQ((*r)["type"], "ack") << r->dump();
  }
  wait_sim(ws, seconds, stepper);
  return r.value_or(json::object());
}

json gripper(WsTestClient& ws, sim::Arm arm, const char* action) {
  auto r = ws.request(
      {{"type", "gripper"}, {"arm", std::string(sim::arm_name(arm))}, {"action", action}});
  EXPECT_TRUE(r.has_value());
  return r.value_or(json::object());
}

// A top-down grasp by `plan` through the WebSocket: open, above the
// pre-grasp pose, down to the grasp, close, lift. Returns the lifted pose.
Eigen::Isometry3d grasp_and_lift(WsTestClient& ws, const sim::GraspPlan& plan,
                                 const sim::TableGeometry& table, live::EnvironmentWorker* step) {
  const sim::Arm arm = plan.arm;
  EXPECT_EQ(gripper(ws, arm, "open")["type"], "ack");
  Eigen::Isometry3d pre = plan.grasp;
  pre.translation() -= plan.grasp.linear().col(0) * plan.approach_distance;
  Eigen::Isometry3d high = pre;
  high.translation().z() = std::max(pre.translation().z(), table.top_z + 0.35);
  const std::uint64_t frames_before = ws.binary_count(1);
  json reach = move(ws, arm, high, 2.5, step);
  EXPECT_TRUE(reach.value("reachable", false)) << reach.dump();
  // the gripper moved: new frames arrived since (when a camera is selected)
  if (frames_before > 0) {
    EXPECT_TRUE(ws.wait_binary(1, frames_before + 2));
  }
  move(ws, arm, pre, 1.5, step);
  move(ws, arm, plan.grasp, 1.5, step);
  EXPECT_EQ(gripper(ws, arm, "close")["type"], "ack");
  wait_sim(ws, 1.0, step);
  Eigen::Isometry3d up = plan.grasp;
  up.translation().z() += plan.lift_height;
  move(ws, arm, up, 1.5, step);
  return up;
}

// The whole task through the WebSocket in one condition: frames, a grasp,
// the label, the placement, the score and the stored demonstration.
void participant_task(const std::string& feedback, const std::string& db = "") {
  // the world moves only when the script steps it: where each command lands
  // in simulated time does not depend on how the machine schedules threads
  Lab lab(0, true, db);
  const std::int64_t env_id = lab.add_environment("bench 1");
  Result<live::EnvironmentWorker*> stepper = lab.server->live().worker(env_id);
  ASSERT_TRUE(stepper.ok()) << stepper.error().to_string();
  live::EnvironmentWorker* const step = *stepper;
  const std::int64_t study = lab.add_study(feedback);
  Participant p = lab.enter(study);
  ASSERT_EQ(p.environment_id, env_id);
  int status = 0;
  auto ws = lab.connect(p.cookie, "/ws", &status);
  ASSERT_TRUE(ws) << "upgrade refused with " << status;
  auto start = ws->wait_type("session_start");
  ASSERT_TRUE(start.has_value());
  EXPECT_EQ((*start)["protocol"], "grasplab.v1");
  EXPECT_EQ((*start)["session_id"], p.session_id);
  EXPECT_EQ((*start)["feedback"], feedback);

  // object clouds at session start, decodable
  ASSERT_TRUE(ws->wait_binary(2, 1));
  auto clouds = live::decode_cloud_frame(ws->latest_binary(2));
  ASSERT_TRUE(clouds.ok()) << clouds.error().to_string();
  EXPECT_GE(clouds->size(), 5u);

  // head camera frames that decode as JPEG
  auto sel = ws->request({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}});
  ASSERT_TRUE(sel.has_value());
  ASSERT_EQ((*sel)["type"], "ack") << sel->dump();
  ASSERT_TRUE(ws->wait_binary(1, 1));
  const std::vector<std::uint8_t> frame = ws->latest_binary(1);
  auto jpeg = live::decode_camera_frame(frame);
  ASSERT_TRUE(jpeg.ok()) << jpeg.error().to_string();
  auto img = sim::decode_jpeg(std::vector<std::uint8_t>(jpeg->begin(), jpeg->end()));
  ASSERT_TRUE(img.ok());
  EXPECT_EQ(img->width, 640);

  // the plan from ground truth in a twin scene of the same seed (the test's
  // knowledge, not the participant's)
  sim::EnvironmentConfig cfg;
  cfg.seed = kSeed;
  auto twin = sim::Environment::create(cfg);
  ASSERT_TRUE(twin.ok());
  auto plan = sim::top_down_grasp_for(**twin, "ball");
  ASSERT_TRUE(plan.ok());
  const sim::Arm arm = plan->arm;
  const sim::TableGeometry table = (*twin)->config().table;
  twin->reset();

  const Eigen::Isometry3d up = grasp_and_lift(*ws, *plan, table, step);

  auto pickup = ws->wait_type("pickup_succeeded");
  ASSERT_TRUE(pickup.has_value());
  EXPECT_EQ((*pickup)["object"], "ball");
  ASSERT_TRUE((*pickup)["demonstration_id"].is_number_integer()) << pickup->dump();
  const std::int64_t demo_id = (*pickup)["demonstration_id"];
  const bool scored = feedback != "none";
  if (scored) {
    auto plus = ws->wait([](const json& j) { return j["type"] == "score" && j["delta"] == 100; });
    ASSERT_TRUE(plus.has_value());
    EXPECT_EQ((*plus)["score"], 100);
  }
  ASSERT_TRUE(ws->wait_type("label_requested").has_value());
  if (feedback == "full") {
    auto fb = ws->wait_type("feedback");
    ASSERT_TRUE(fb.has_value());
    const std::string text = (*fb)["text"];
    EXPECT_NE(std::find(live::kSuccessPhrases.begin(), live::kSuccessPhrases.end(), text),
              live::kSuccessPhrases.end())
        << text;
  } else {
    EXPECT_TRUE(ws->all("feedback").empty());
  }

  // label -> the highlighted section
  const std::size_t mark = ws->size();
  auto lr = ws->request({{"type", "label"}, {"text", "hacky sack"}});
  ASSERT_TRUE(lr.has_value());
  ASSERT_EQ((*lr)["type"], "ack") << lr->dump();
  auto target = ws->wait_type("placement_target", 30s, mark);
  ASSERT_TRUE(target.has_value());
  const int section = (*target)["section"];
  ASSERT_GE(section, 0);
  ASSERT_LE(section, 5);

  // carry it at the lift height above the section's centre, lower it until
  // it nearly touches the table and let go
  Eigen::Vector2d lo, hi;
  table.section_bounds(section, lo, hi);
  Eigen::Isometry3d above = up;
  above.translation().head<2>() = 0.5 * (lo + hi);
  json carry = move(*ws, arm, above, 3.0, step);
  EXPECT_TRUE(carry.value("reachable", false)) << "section " << section << ": " << carry.dump();
  Eigen::Isometry3d over = above;
  over.translation().z() = table.top_z + 0.05;
  move(*ws, arm, over, 2.0, step);
  wait_sim(*ws, 1.0, step);
  const std::uint64_t clouds_before = ws->binary_count(2);
  EXPECT_EQ(gripper(*ws, arm, "open")["type"], "ack");
  const auto is_placement = [](const json& j) {
    return j["type"] == "placement_succeeded" || j["type"] == "placement_failed";
  };
  // the released ball comes to rest within 20 s of simulated time
  std::optional<json> placed;
  for (int i = 0; i < 200 && !(placed = ws->wait(is_placement, 1ms, mark)); ++i)
    wait_sim(*ws, 0.1, step);
  if (!placed) placed = ws->wait(is_placement, 10s, mark);
  ASSERT_TRUE(placed.has_value());
  EXPECT_EQ((*placed)["type"], "placement_succeeded") << placed->dump();
  const std::int64_t expected = scored ? 150 : 0;
  if (scored) {
    auto fifty = ws->wait([](const json& j) { return j["type"] == "score" && j["delta"] == 50; });
    ASSERT_TRUE(fifty.has_value());
    EXPECT_EQ((*fifty)["score"], 150);
  } else {
    EXPECT_TRUE(ws->all("score").empty());
  }
  // the scene settles again (the open gripper still beside the ball): new clouds
  bool new_clouds = false;
  for (int i = 0; i < 100 && !(new_clouds = ws->wait_binary(2, clouds_before + 1, 1ms)); ++i)
    wait_sim(*ws, 0.1, step);
  EXPECT_TRUE(new_clouds || ws->wait_binary(2, clouds_before + 1, 10s));
  wait_sim(*ws, 0.5, step);

  // what the database holds
  auto db = lab.db();
  auto d = db->demonstrations().get(demo_id);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_GT(d->cloud.points.size(), 50u);
  EXPECT_EQ(d->summary.session_id, p.session_id);
  EXPECT_EQ(d->summary.environment_id, env_id);
  EXPECT_EQ(d->summary.gripper_pose.frame, "base_link");
  ASSERT_TRUE(d->summary.label.has_value());
  EXPECT_EQ(*d->summary.label, "hacky sack");
  EXPECT_EQ(d->left_finger.values.size(), 15u);
  EXPECT_TRUE(sim::decode_jpeg(d->head_image_jpeg).ok());
  auto gt = db->demonstrations().ground_truth(demo_id);
  ASSERT_TRUE(gt.ok());
  EXPECT_EQ(gt->object_name, "ball");
  auto s = db->sessions().get(p.session_id);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->score, expected);
  EXPECT_EQ(s->measures.successful_pickups, 1);
  EXPECT_EQ(s->measures.successful_placements, 1);

  // finishing over HTTP ends the live session with the code the page shows
  Reply fin = p.http->post("/api/me/finish", json{{"study_id", study}});
  ASSERT_EQ(fin.status, 200) << fin.body;
  auto end = ws->wait_type("session_end");
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ((*end)["completion_code"], fin.j()["completion_code"]);
  EXPECT_EQ((*end)["reason"], "finished");  // docs/protocol.md §3
  if (scored) {
    EXPECT_EQ((*end)["score"], 150);
    EXPECT_EQ((*end)["rank"], 1);  // the only participant of the study
    EXPECT_EQ((*end)["participants"], 1);
  } else {
    EXPECT_FALSE(end->contains("rank"));
  }
  EXPECT_TRUE(ws->wait_closed());
  EXPECT_EQ(ws->close_code(), server::kWsCloseSessionEnded);
}

TEST(LiveLab, ParticipantTaskWithoutFeedback) {
  participant_task("none");
}
TEST(LiveLab, ParticipantTaskWithScore) {
  participant_task("score");
}
TEST(LiveLab, ParticipantTaskWithFullFeedback) {
  participant_task("full");
}
// The same session end to end on PostgreSQL (a throwaway cluster,
// tests/storage/pg_test_cluster.hpp): the lab, its DbWriter and every
// record the participant makes, read back from the PostgreSQL database.
TEST(LiveLab, ParticipantTaskOnPostgreSQL) {
  if (storage::testing::skip_pg()) GTEST_SKIP() << "GRASPLAB_SKIP_PG=1";
  std::string error;
  const std::string url = storage::testing::new_pg_database(&error);
  ASSERT_FALSE(url.empty()) << error;
  participant_task("score", url);
}

TEST(LiveLab, SlotEndClosesTheSessionWithItsCompletionCode) {
  Lab lab;
  lab.add_environment("bench 1");
  const std::int64_t study = lab.add_study("full", 60);
  Participant p = lab.enter(study);
  auto ws = lab.connect(p.cookie);
  ASSERT_TRUE(ws);
  ASSERT_TRUE(ws->wait_type("session_start").has_value());
  // idle phrases come from the same clock
  lab.clock.advance_ms(21'000);
  auto idle = ws->wait_type("feedback", 30s);
  ASSERT_TRUE(idle.has_value());
  EXPECT_TRUE((*idle)["text"] == "Let's get some objects!" ||
              (*idle)["text"] == "Take your time to figure it out...")
      << idle->dump();
  lab.clock.advance_ms(40'000);  // past the 60 s session length
  auto end = ws->wait_type("session_end", 30s);
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ((*end)["reason"], "slot_ended");
  const std::string code = (*end)["completion_code"];
  EXPECT_EQ(code.size(), 10u);
  EXPECT_TRUE(ws->wait_closed());
  EXPECT_EQ(ws->close_code(), server::kWsCloseSessionEnded);

  // stored: completed with that code, on the link too; the environment is free again
  std::optional<storage::ParticipantSession> stored;
  for (int i = 0; i < 500; ++i) {
    auto s = lab.db()->sessions().get(p.session_id);
    if (s.ok() && s->status != storage::SessionStatus::active) {
      stored = *s;
      break;
    }
    std::this_thread::sleep_for(10ms);
  }
  ASSERT_TRUE(stored.has_value());
  EXPECT_EQ(stored->status, storage::SessionStatus::completed);
  ASSERT_TRUE(stored->completion_code.has_value());
  EXPECT_EQ(*stored->completion_code, code);
  // the link gets it when the App has stored the end (the lab's control thread)
  json link_code;
  for (int i = 0; i < 500 && !link_code.is_string(); ++i) {
    Reply links = lab.researcher->get("/api/studies/" + std::to_string(study) + "/links");
    ASSERT_EQ(links.status, 200);
    link_code = links.j()["links"][0]["completion_code"];
    if (!link_code.is_string()) std::this_thread::sleep_for(10ms);
  }
  EXPECT_EQ(link_code, code);
  // a new connection is refused: the session is over
  int status = 0;
  EXPECT_FALSE(lab.connect(p.cookie, "/ws", &status));
  EXPECT_EQ(status, 404);
  // and the next participant gets the environment
  Participant next = lab.enter(study);
  EXPECT_GT(next.session_id, 0);
}

TEST(LiveLab, BusyEnvironmentsSpectatorsAndRefusedUpgrades) {
  Lab lab;
  lab.add_environment("bench 1");
  const std::int64_t study = lab.add_study("score");
  Participant first = lab.enter(study);
  // one environment: a second participant waits in the queue and cannot enter
  Participant second = lab.enter(study, 403);
  EXPECT_EQ(second.queue_status, "waiting");
  int status = 0;
  EXPECT_FALSE(lab.connect(second.cookie, "/ws", &status));
  EXPECT_EQ(status, 404);  // no active session of theirs
  EXPECT_FALSE(
      lab.connect(second.cookie, "/ws?session=" + std::to_string(first.session_id), &status));
  EXPECT_EQ(status, 404);
  // no cookie, a foreign origin, a participant trying to watch
  EXPECT_FALSE(lab.connect("", "/ws", &status));
  EXPECT_EQ(status, 401);
  {
    WsTestClient::Options o;
    o.cookie = first.cookie;
    o.origin = "http://evil.example";
    EXPECT_FALSE(WsTestClient::connect(lab.server->port(), o, &status));
    EXPECT_EQ(status, 403);
  }
  EXPECT_FALSE(lab.connect(first.cookie, "/ws?watch=" + std::to_string(first.session_id), &status));
  EXPECT_EQ(status, 403);

  auto ws = lab.connect(first.cookie);
  ASSERT_TRUE(ws);
  ASSERT_TRUE(ws->wait_type("session_start").has_value());
  ASSERT_EQ((*ws->request({{"type", "select_camera"}, {"camera", "head"}, {"fps", 10}}))["type"],
            "ack");

  // a researcher watches read-only
  std::string rcookie = "grasplab_session=" + lab.researcher->http.cookies()["grasplab_session"];
  auto watch = lab.connect(rcookie, "/ws?watch=" + std::to_string(first.session_id), &status);
  ASSERT_TRUE(watch) << status;
  auto hello = watch->wait_type("watching");
  ASSERT_TRUE(hello.has_value());
  EXPECT_EQ((*hello)["session_id"], first.session_id);
  // where the session stands, at once (the scene is still)
  EXPECT_TRUE(watch->wait_type("state", 10s).has_value());
  EXPECT_TRUE(watch->wait_binary(2, 1, 10s));  // the object clouds
  auto denied = watch->request({{"type", "gripper"}, {"arm", "left"}, {"action", "close"}});
  ASSERT_TRUE(denied.has_value());
  EXPECT_EQ((*denied)["type"], "error");
  EXPECT_EQ((*denied)["code"], "read_only");
  // ... but sees the participant's camera and events
  EXPECT_TRUE(watch->wait_binary(1, 1));
  const std::size_t mark = watch->size();
  auto head = ws->request({{"type", "head"}, {"pan_steps", 1}, {"tilt_steps", 0}});
  ASSERT_TRUE(head.has_value());
  EXPECT_EQ((*head)["type"], "ack");
  EXPECT_TRUE(watch->wait_type("state", 30s, mark).has_value());

  // a reconnect of the participant takes over; the old socket is closed with 4001
  auto again = lab.connect(first.cookie);
  ASSERT_TRUE(again);
  auto resumed = again->wait_type("session_start");
  ASSERT_TRUE(resumed.has_value());
  EXPECT_TRUE((*resumed).value("resumed", false));
  EXPECT_TRUE(ws->wait_closed());
  EXPECT_EQ(ws->close_code(), server::kWsCloseReplaced);
  auto hb = again->request({{"type", "heartbeat"}});
  ASSERT_TRUE(hb.has_value());
  EXPECT_EQ((*hb)["type"], "ack");
}

TEST(LiveLab, BadInputIsAnsweredAndEveryoneGoesOn) {
  Lab lab;
  lab.add_environment("bench 1");
  lab.add_environment("bench 2");
  const std::int64_t study = lab.add_study("score");
  Participant a = lab.enter(study);
  Participant b = lab.enter(study);
  ASSERT_NE(a.environment_id, b.environment_id);
  auto wa = lab.connect(a.cookie);
  auto wb = lab.connect(b.cookie);
  ASSERT_TRUE(wa && wb);
  ASSERT_TRUE(wa->wait_type("session_start").has_value());
  ASSERT_TRUE(wb->wait_type("session_start").has_value());
  ASSERT_EQ((*wb->request({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}}))["type"],
            "ack");

  auto expect_error = [&](const std::string& text, const std::string& code,
                          const std::string& field) {
    const std::size_t mark = wa->size();
    wa->send_text(text);
    auto e = wa->wait_type("error", 30s, mark);
    ASSERT_TRUE(e.has_value()) << text;
    EXPECT_EQ((*e)["code"], code) << text << " -> " << e->dump();
    if (!field.empty()) {
      EXPECT_EQ((*e)["field"], field) << text << " -> " << e->dump();
    }
  };
  expect_error("{not json", "bad_json", "");
  expect_error(R"({"type":"teleport","id":1})", "unknown_type", "type");
  expect_error(R"({"type":"head","id":2,"pan_steps":"left","tilt_steps":0})", "wrong_type",
               "pan_steps");
  expect_error(R"({"type":"head","id":3,"pan_steps":1,"tilt_steps":0,"speed":2})", "unknown_field",
               "speed");
  expect_error(R"({"type":"head","id":4,"pan_steps":9,"tilt_steps":0})", "out_of_range",
               "pan_steps");
  expect_error(
      R"({"type":"set_gripper_target","id":5,"arm":"left","position":{"x":NaN,"y":0,"z":1},"orientation":{"w":1,"x":0,"y":0,"z":0}})",
      "bad_json", "");
  expect_error(
      R"({"type":"set_gripper_target","id":6,"arm":"left","position":{"x":1e400,"y":0,"z":1},"orientation":{"w":1,"x":0,"y":0,"z":0}})",
      "bad_json", "");
  expect_error(
      R"({"type":"set_gripper_target","id":7,"arm":"left","position":{"x":9,"y":0,"z":1},"orientation":{"w":1,"x":0,"y":0,"z":0}})",
      "out_of_range", "position.x");
  expect_error(R"({"type":"label","id":8,"text":"cup"})", "invalid_state", "");
  expect_error(
      std::string(R"({"type":"heartbeat","id":9,"pad":")") + std::string(20000, 'x') + "\"}",
      "too_large", "");
  {
    const std::size_t mark = wa->size();
    wa->send_binary(std::vector<std::uint8_t>(100, 7));
    auto e = wa->wait_type("error", 30s, mark);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ((*e)["code"], "wrong_type");
  }
  // a flood: the bucket (burst 120, 60/s) runs dry and the rest is rate
  // limited; what got through may find the worker's queue full ("busy").
  // Every command is answered.
  {
    const std::size_t mark = wa->size();
    for (int i = 0; i < 200; ++i) wa->send(json{{"type", "heartbeat"}, {"id", 10'000 + i}});
    std::set<std::int64_t> answered;
    const auto deadline = std::chrono::steady_clock::now() + 120s;
    while (answered.size() < 200 && std::chrono::steady_clock::now() < deadline) {
      wa->wait([](const json&) { return true; }, 1s, wa->size());
      answered.clear();
      for (std::size_t i = mark; i < wa->size(); ++i) {
        const json j = wa->at(i);
        if (j.contains("id") && j["id"].is_number_integer() && j["id"] >= 10'000)
          answered.insert(j["id"].get<std::int64_t>());
      }
    }
    EXPECT_EQ(answered.size(), 200u);
    int limited = 0;
    for (std::size_t i = mark; i < wa->size(); ++i)
      if (wa->at(i).value("code", "") == "rate_limited") ++limited;
    EXPECT_GE(limited, 1);    // the bucket ran dry
    EXPECT_LE(limited, 100);  // most of the burst went through (the earlier commands used some)
  }
  // wall time refills the bucket; commands that found the worker's queue
  // full were answered "busy" and a retry later goes through
  std::optional<json> hb;
  const auto retry_until = std::chrono::steady_clock::now() + 60s;
  do {
    std::this_thread::sleep_for(50ms);
    hb = wa->request({{"type", "heartbeat"}});
    ASSERT_TRUE(hb.has_value());
  } while ((*hb)["type"] != "ack" && std::chrono::steady_clock::now() < retry_until);
  EXPECT_EQ((*hb)["type"], "ack") << hb->dump();
  EXPECT_FALSE(wa->closed());

  // over the hard message limit: that connection is closed (1009) ...
  wa->send_text(std::string(100'000, ' '));
  EXPECT_TRUE(wa->wait_closed());
  EXPECT_EQ(wa->close_code(), 1009);
  // ... the other participant never noticed (frames render on change: look
  // around, one head step per frame — steps sent faster than the frame
  // period share a frame, latest wins)
  for (int i = 0; i < 3; ++i) {
    const std::uint64_t nb = wb->binary_count(1);
    EXPECT_EQ((*wb->request(
                  {{"type", "head"}, {"pan_steps", i % 2 ? -1 : 1}, {"tilt_steps", 0}}))["type"],
              "ack");
    ASSERT_TRUE(wb->wait_binary(1, nb + 1)) << "no frame after head step " << i;
  }
  auto hb2 = wb->request({{"type", "heartbeat"}});
  ASSERT_TRUE(hb2.has_value());
  EXPECT_EQ((*hb2)["type"], "ack");
  // and the first may come back inside the session
  auto back = lab.connect(a.cookie);
  ASSERT_TRUE(back);
  EXPECT_TRUE(back->wait_type("session_start").has_value());
}

// The 1009 close of a message over the limit must reach a client that is
// being sent frames at the time: the close frame is written while a frame
// write may be in flight, and the socket must not be cut before it (seen:
// close code 0 — an RST overtook the close frame). Five rounds, each on a
// fresh connection of the same participant with the head camera at 30 fps.
TEST(LiveLab, AnOversizeMessageIsClosedWith1009WhileFramesStream) {
  Lab lab;
  lab.add_environment("bench 1");
  const std::int64_t study = lab.add_study("score");
  Participant a = lab.enter(study);
  for (int round = 0; round < 5; ++round) {
    auto ws = lab.connect(a.cookie);
    ASSERT_TRUE(ws);
    ASSERT_TRUE(ws->wait_type("session_start").has_value()) << "round " << round;
    ASSERT_EQ((*ws->request({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}}))["type"],
              "ack");
    // frames render on change: keep the head moving so frames are in flight
    for (int i = 0; i < 4; ++i) {
      const std::uint64_t nb = ws->binary_count(1);
      ws->send_text(
          json(
              {{"type", "head"}, {"id", 100 + i}, {"pan_steps", i % 2 ? -1 : 1}, {"tilt_steps", 0}})
              .dump());
      ASSERT_TRUE(ws->wait_binary(1, nb + 1)) << "round " << round << ": no frame";
    }
    ws->send_text(
        json({{"type", "head"}, {"id", 200}, {"pan_steps", 1}, {"tilt_steps", 0}}).dump());
    ws->send_text(std::string(100'000, ' '));
    EXPECT_TRUE(ws->wait_closed()) << "round " << round;
    EXPECT_EQ(ws->close_code(), 1009) << "round " << round;
  }
}

// Resident set size of this process in kB (the server runs in-process).
// A researcher's own object in a library set: the environment resolves the
// set (built-in and library members), a participant session runs on it and
// its pickup is stored as a demonstration of that object.
TEST(LiveLab, ALibraryObjectSetRunsALiveSessionAndItsPickupIsStored) {
  Lab lab(0, true);
  // a textured 5 x 5 x 9 cm box, through the importer as an upload would go
  Result<trials::IntakeResult> in =
      trials::intake_object(grasplab::testing::textured_box("crate", 0.05, 0.05, 0.09));
  ASSERT_TRUE(in.ok()) << in.error().to_string();
  EXPECT_TRUE(in->problems.empty());
  {
    auto db = lab.db();
    auto added = db->objects().add_object(in->object);
    ASSERT_TRUE(added.ok()) << added.error().to_string();
    storage::NewObjectSet ns;
    ns.name = "my objects";
    ns.members.push_back({.builtin = "ball"});
    ns.members.push_back({.object_id = added->id});
    ns.members.push_back({.builtin = "bowl"});
    ASSERT_TRUE(db->objects().create_set(ns).ok());
  }
  // a set that does not resolve is refused, naming the field
  Reply bad =
      lab.researcher->post("/api/environments", json{{"name", "x"}, {"object_set", "no such set"}});
  EXPECT_EQ(bad.status, 422) << bad.body;  // invalid_argument (docs/api.md)
  EXPECT_EQ(bad.error_field(), "object_set") << bad.body;
  Reply r = lab.researcher->post(
      "/api/environments", json{{"name", "bench"}, {"object_set", "my objects"}, {"seed", kSeed}});
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["objects"], json({"ball", "crate", "bowl"})) << r.body;
  const std::int64_t env_id = r.j()["environment"]["id"];
  {
    // the set cannot go while the environment names it
    auto db = lab.db();
    auto set = db->objects().find_set("my objects");
    ASSERT_TRUE(set.ok());
    Status del = db->objects().delete_set(set->id);
    ASSERT_FALSE(del.ok());
    EXPECT_EQ(del.error().code, "conflict");
  }
  Result<live::EnvironmentWorker*> stepper = lab.server->live().worker(env_id);
  ASSERT_TRUE(stepper.ok()) << stepper.error().to_string();
  live::EnvironmentWorker* const step = *stepper;

  const std::int64_t study = lab.add_study("score");
  Participant p = lab.enter(study);
  ASSERT_EQ(p.environment_id, env_id);
  auto ws = lab.connect(p.cookie);
  ASSERT_TRUE(ws);
  ASSERT_TRUE(ws->wait_type("session_start").has_value());
  ASSERT_TRUE(ws->wait_binary(2, 1));
  auto clouds = live::decode_cloud_frame(ws->latest_binary(2));
  ASSERT_TRUE(clouds.ok());
  EXPECT_EQ(clouds->size(), 3u);  // ball, crate, bowl

  // the test's plan from ground truth in a twin scene of the same objects
  sim::EnvironmentConfig cfg;
  cfg.seed = kSeed;
  {
    auto db = lab.db();
    auto objects = trials::resolve_object_set(*db, "my objects");
    ASSERT_TRUE(objects.ok()) << objects.error().to_string();
    cfg.objects = std::move(objects->objects);
  }
  auto twin = sim::Environment::create(cfg);
  ASSERT_TRUE(twin.ok());
  auto plan = sim::top_down_grasp_for(**twin, "crate");
  ASSERT_TRUE(plan.ok()) << plan.error().to_string();
  const sim::TableGeometry table = (*twin)->config().table;
  twin->reset();

  grasp_and_lift(*ws, *plan, table, step);
  auto pickup = ws->wait_type("pickup_succeeded");
  ASSERT_TRUE(pickup.has_value());
  EXPECT_EQ((*pickup)["object"], "crate");
  const std::int64_t demo_id = (*pickup)["demonstration_id"];
  auto db = lab.db();
  auto gt = db->demonstrations().ground_truth(demo_id);
  ASSERT_TRUE(gt.ok());
  EXPECT_EQ(gt->object_name, "crate");
  auto d = db->demonstrations().get(demo_id);
  ASSERT_TRUE(d.ok());
  EXPECT_GT(d->cloud.points.size(), 50u);
  EXPECT_EQ(d->summary.environment_id, env_id);
}

// A set that asks for varied poses: the live scene lays its objects as their
// resting rules allow. A 4 x 4 x 16 cm tower that may lie free stands 16 cm
// tall in an upright scene; dropped free it comes to rest on a long side
// (the seed is fixed, so the test is deterministic).
TEST(LiveLab, AnObjectSetWithVariedPosesLaysItsObjectsDown) {
  Lab lab(0, true);
  Result<trials::IntakeResult> in = trials::intake_object(
      grasplab::testing::textured_box("tower", 0.04, 0.04, 0.16, R"(, "resting": "free")"));
  ASSERT_TRUE(in.ok()) << in.error().to_string();
  {
    auto db = lab.db();
    auto added = db->objects().add_object(in->object);
    ASSERT_TRUE(added.ok()) << added.error().to_string();
    for (bool varied : {false, true}) {
      storage::NewObjectSet ns;
      ns.name = varied ? "lying" : "standing";
      ns.varied_poses = varied;
      ns.members.push_back({.object_id = added->id});
      ASSERT_TRUE(db->objects().create_set(ns).ok());
    }
    auto set = db->objects().find_set("lying");
    ASSERT_TRUE(set.ok());
    EXPECT_TRUE(set->varied_poses);
    auto resolved = trials::resolve_object_set(*db, "lying");
    ASSERT_TRUE(resolved.ok()) << resolved.error().to_string();
    EXPECT_TRUE(resolved->varied_poses);
    EXPECT_FALSE(trials::resolve_object_set(*db, "standing")->varied_poses);
  }
  // the set's poses show in its reply
  Reply sets = lab.researcher->get("/api/object-sets");
  ASSERT_EQ(sets.status, 200) << sets.body;
  std::map<std::string, std::string> poses;
  const json listed = sets.j();
  for (const json& s : listed["sets"]) poses[s["name"]] = s["poses"];
  EXPECT_EQ(poses["lying"], "varied");
  EXPECT_EQ(poses["standing"], "upright");

  // the tallest point of the tower's cloud above the table, as a participant sees it
  const std::int64_t study = lab.add_study("score");
  auto tower_height = [&](const std::string& set, const std::string& env_name) -> double {
    Reply r = lab.researcher->post("/api/environments",
                                   json{{"name", env_name}, {"object_set", set}, {"seed", kSeed}});
    EXPECT_EQ(r.status, 201) << r.body;
    if (r.status != 201) return -1;
    const std::int64_t env_id = r.j()["environment"]["id"];
    // the earlier participant keeps the other environment: this one gets the new one
    Participant p = lab.enter(study);
    EXPECT_EQ(p.environment_id, env_id);
    auto ws = lab.connect(p.cookie);
    if (!ws || !ws->wait_type("session_start") || !ws->wait_binary(2, 1)) return -1;
    auto clouds = live::decode_cloud_frame(ws->latest_binary(2));
    if (!clouds.ok() || clouds->size() != 1) return -1;
    float lo = 1e9f, hi = -1e9f;
    for (const auto& pt : clouds->front().points) {
      lo = std::min(lo, pt.z);
      hi = std::max(hi, pt.z);
    }
    return hi - sim::EnvironmentConfig{}.table.top_z;
  };
  const double standing = tower_height("standing", "upright tower");
  EXPECT_GT(standing, 0.14);
  const double lying = tower_height("lying", "tower lying free");
  EXPECT_GT(lying, 0.02);
  EXPECT_LT(lying, 0.07);  // on a 4 cm side, not on its 4 x 4 cm end
}

// A recorded demonstration as a researcher brings it (docs/import.md): a
// segmented cloud as PCD (a 6 x 4 x 10 cm box's visible faces, red front,
// 3 mm spacing, base_link) and its JSON.
std::vector<storage::ObjectFile> recording(const std::string& name, const std::string& label,
                                           double yaw) {
  PointCloud c;
  const Eigen::Isometry3d t =
      Eigen::Translation3d(0.6, 0.0, 0.72) * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
  auto add = [&](double x, double y, double z, std::uint8_t r, std::uint8_t g) {
    const Eigen::Vector3d p = t * Eigen::Vector3d(x, y, z);
    c.points.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()),
                        static_cast<float>(p.z()), r, g, 40});
  };
  for (double a = -0.03; a <= 0.03; a += 0.003)
    for (double b = 0; b <= 0.1; b += 0.003) add(-0.02, a, b, 220, 30);  // front, red
  for (double a = -0.03; a <= 0.03; a += 0.003)
    for (double b = -0.02; b <= 0.02; b += 0.003) add(b, a, 0.1, 40, 200);  // top, green
  for (double a = -0.02; a <= 0.02; a += 0.003)
    for (double b = 0; b <= 0.1; b += 0.003) add(a, -0.03, b, 40, 40);  // side, dark
  const std::string pcd = encode_pcd_binary(c);
  const std::string side =
      json{{"label", label},
           {"gripper_pose",
            {{"position", {{"x", 0.6}, {"y", 0.0}, {"z", 0.78}}},
             {"orientation", {{"w", 0.7071}, {"x", 0}, {"y", 0.7071}, {"z", 0}}}}}}
          .dump();
  return {{name + ".pcd", {pcd.begin(), pcd.end()}}, {name + ".json", {side.begin(), side.end()}}};
}

// Recorded demonstrations brought in through the API: checked whole before
// anything is stored, then one study holds them.
TEST(LiveLab, RecordedDemonstrationsImportThroughTheApi) {
  Lab lab;
  std::vector<storage::ObjectFile> files;
  for (int i = 0; i < 3; ++i)
    for (auto& f : recording("box" + std::to_string(i), "tea box", 0.4 * i))
      files.push_back(std::move(f));
  std::vector<storage::ObjectFile> with_bad = files;
  const std::string no_label = R"({"gripper_pose": {"position": {"x": 0, "y": 0, "z": 1},
      "orientation": {"w": 1, "x": 0, "y": 0, "z": 0}}})";
  for (auto& f : recording("bad", "x", 0)) with_bad.push_back(std::move(f));
  with_bad.back().bytes.assign(no_label.begin(), no_label.end());
  auto upload = [&](const std::string& query, const std::vector<std::uint8_t>& archive,
                    const std::string& type = "application/zip") {
    return lab.researcher->send("POST", "/api/demonstrations/import" + query,
                                std::string(archive.begin(), archive.end()),
                                {{"Content-Type", type}});
  };
  auto count = [&] {
    auto db = lab.db();
    auto n = db->demonstrations().count({});
    return n.ok() ? *n : -1;
  };
  // one bad recording: nothing is stored, each rejection names its file and field
  Reply r = upload("?study=recorded%20mugs", grasplab::testing::zip_of(with_bad));
  EXPECT_EQ(r.status, 422) << r.body;
  ASSERT_EQ(r.j()["import"]["rejected"].size(), 1u) << r.body;
  EXPECT_EQ(r.j()["import"]["rejected"][0]["file"], "bad.pcd");
  EXPECT_NE(r.j()["import"]["rejected"][0]["reason"].get<std::string>().find("label"),
            std::string::npos)
      << r.body;
  EXPECT_EQ(r.body.find("grasplab_import_"), std::string::npos) << "no temporary path: " << r.body;
  EXPECT_EQ(count(), 0);
  // a dry run checks only
  r = upload("?study=recorded%20mugs&dry_run=1", grasplab::testing::tar_gz_of(files),
             "application/gzip");
  EXPECT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.j()["import"]["would_import"], 3);
  EXPECT_EQ(count(), 0);
  // skip_bad stores the good ones into a new study of that name
  r = upload("?study=recorded%20mugs&skip_bad=1", grasplab::testing::zip_of(with_bad));
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["import"]["imported"], 3);
  EXPECT_EQ(r.j()["import"]["study_name"], "recorded mugs");
  EXPECT_EQ(r.j()["import"]["per_label"]["tea box"], 3);
  const std::int64_t study = r.j()["import"]["study_id"];
  Reply list = lab.researcher->get("/api/demonstrations?study_id=" + std::to_string(study));
  ASSERT_EQ(list.status, 200) << list.body;
  ASSERT_EQ(list.j()["demonstrations"].size(), 3u) << list.body;
  EXPECT_EQ(list.j()["demonstrations"][0]["label"], "tea box");
  EXPECT_GT(list.j()["demonstrations"][0]["point_count"].get<int>(), 500);
  // bad requests: no study, a hostile archive, JSON instead of an archive,
  // an unknown study id; a participant may not import
  EXPECT_EQ(upload("", grasplab::testing::zip_of(files)).error_field(), "study");
  std::vector<storage::ObjectFile> evil = files;
  evil.push_back({"../escape.pcd", {1, 2, 3}});
  r = upload("?study=x", grasplab::testing::zip_of(evil));
  EXPECT_EQ(r.status, 422) << r.body;
  EXPECT_EQ(r.error_field(), "archive") << r.body;
  r = lab.researcher->post("/api/demonstrations/import?study=x", json{{"a", 1}});
  EXPECT_EQ(r.status, 415) << r.body;
  r = upload("?study=999", grasplab::testing::zip_of(files));
  EXPECT_EQ(r.status, 404) << r.body;
  EXPECT_EQ(count(), 3);
  lab.add_environment("bench");
  const std::int64_t s2 = lab.add_study("none");
  Participant p = lab.enter(s2);
  r = p.http->send("POST", "/api/demonstrations/import?study=x",
                   std::string(reinterpret_cast<const char*>(files[0].bytes.data()), 10),
                   {{"Content-Type", "application/zip"}});
  EXPECT_EQ(r.status, 403) << r.body;
}

long rss_kb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

TEST(LiveLab, AClientThatNeverReadsStaysBoundedAndOthersKeepTheirFrames) {
  Lab lab(1.0);  // real time: frames at the subscribed rate
  lab.add_environment("bench 1");
  lab.add_environment("bench 2");
  const std::int64_t study = lab.add_study("score");
  Participant good = lab.enter(study);
  Participant other = lab.enter(study);
  auto wg = lab.connect(good.cookie);
  ASSERT_TRUE(wg);
  ASSERT_TRUE(wg->wait_type("session_start").has_value());
  ASSERT_EQ((*wg->request({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}}))["type"],
            "ack");

  // The good client's frames over a window in which the other environment
  // is just as busy (head camera at 30 fps, the head moving: frames render
  // on change); first with the other client reading, then with a client
  // of the same session that never reads. Only the reading differs.
  auto count_frames = [&](WsTestClient& busy, std::chrono::milliseconds span) {
    const std::uint64_t n0 = wg->binary_count(1);
    const auto end = std::chrono::steady_clock::now() + span;
    int pan = 1, id = 1;
    while (std::chrono::steady_clock::now() < end) {
      wg->send(json{{"type", "head"}, {"id", id++}, {"pan_steps", pan}, {"tilt_steps", 0}});
      busy.send(json{{"type", "head"}, {"id", id++}, {"pan_steps", pan}, {"tilt_steps", 0}});
      pan = -pan;
      std::this_thread::sleep_for(100ms);
    }
    return wg->binary_count(1) - n0;
  };
  std::uint64_t reading = 0;
  {
    auto wr = lab.connect(other.cookie);
    ASSERT_TRUE(wr);
    ASSERT_TRUE(wr->wait_type("session_start").has_value());
    ASSERT_EQ((*wr->request({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}}))["type"],
              "ack");
    count_frames(*wr, 1s);  // warm up
    reading = count_frames(*wr, 4s);
    EXPECT_GT(wr->binary_count(1), 10u);
  }
  ASSERT_GT(reading, 10u);

  // the same session again, from a client that never reads; small socket buffer
  WsTestClient::Options o;
  o.cookie = other.cookie;
  o.origin = lab.origin();
  o.read = false;
  o.receive_buffer_bytes = 4096;
  auto stalled = WsTestClient::connect(lab.server->port(), o);
  ASSERT_TRUE(stalled);
  stalled->send(json{{"type", "select_camera"}, {"id", 1}, {"camera", "head"}, {"fps", 30}});
  count_frames(*stalled, 1s);
  const long rss0 = rss_kb();
  const std::uint64_t not_reading = count_frames(*stalled, 4s);
  const long rss1 = rss_kb();
  EXPECT_GE(static_cast<double>(not_reading), 0.5 * static_cast<double>(reading))
      << "frames in 4 s: next to a reading client " << reading << ", next to a stalled one "
      << not_reading;
  // the stalled connection holds one frame in flight and bounded text
  EXPECT_LT(rss1 - rss0, 64 * 1024) << "RSS grew " << (rss1 - rss0) << " kB";
  auto hb = wg->request({{"type", "heartbeat"}});
  ASSERT_TRUE(hb.has_value());
  EXPECT_EQ((*hb)["type"], "ack");
}

// Issue 19 "Slow connections": a client that acknowledges its camera
// frames (frame_ack) gets `stream` figures from the adaptation (acks seen,
// quality and frame rate within the server's limits), a spectator gets the
// same figures for the participant's session, and a bad frame_ack is an
// error naming the field while the session goes on.
TEST(LiveLab, FrameAcksDriveTheStreamAndItsFiguresReachSpectators) {
  Lab lab(1.0);
  lab.add_environment("bench 1");
  const std::int64_t study = lab.add_study("score");
  Participant p = lab.enter(study);
  auto ws = lab.connect(p.cookie);
  ASSERT_TRUE(ws);
  ASSERT_TRUE(ws->wait_type("session_start").has_value());
  ASSERT_EQ((*ws->request({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}}))["type"],
            "ack");
  std::string rcookie = "grasplab_session=" + lab.researcher->http.cookies()["grasplab_session"];
  auto watch = lab.connect(rcookie, "/ws?watch=" + std::to_string(p.session_id));
  ASSERT_TRUE(watch);
  ASSERT_TRUE(watch->wait_type("watching").has_value());

  auto bad = ws->request({{"type", "frame_ack"}, {"camera", "head"}, {"seq", 0}});
  ASSERT_TRUE(bad.has_value());
  EXPECT_EQ((*bad)["code"], "out_of_range");
  EXPECT_EQ((*bad)["field"], "seq");

  // move the head and acknowledge every frame that arrives, until the
  // participant's socket reports figures measured from acks (bounded)
  std::optional<json> figures;
  std::uint64_t acked = 0;
  int pan = 1, id = 1;
  for (int turn = 0; turn < 600 && !figures; ++turn) {
    if (turn % 10 == 0) {
      ws->send(json{{"type", "head"}, {"id", id++}, {"pan_steps", pan}, {"tilt_steps", 0}});
      pan = -pan;
    }
    if (ws->binary_count(1) > acked) {
      acked = ws->binary_count(1);
      const std::vector<std::uint8_t> f = ws->latest_binary(1);
      ASSERT_GE(f.size(), 32u);
      const std::uint32_t seq = static_cast<std::uint32_t>(f[8]) | (f[9] << 8) | (f[10] << 16) |
                                (static_cast<std::uint32_t>(f[11]) << 24);
      ws->send(json{{"type", "frame_ack"}, {"id", id++}, {"camera", "head"}, {"seq", seq}});
    }
    for (const json& m : ws->all("stream"))
      if (m.value("acks", false) && m.value("fps", 0.0) > 0) figures = m;
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(figures.has_value()) << "no stream event measured from acks; frames " << acked;
  EXPECT_EQ((*figures)["session_id"], p.session_id);
  EXPECT_GE((*figures)["quality"].get<int>(), 20);  // the server's default range 20..75
  EXPECT_LE((*figures)["quality"].get<int>(), 75);
  EXPECT_GE((*figures)["target_fps"].get<int>(), 10);
  EXPECT_LE((*figures)["target_fps"].get<int>(), 30);
  EXPECT_GT((*figures)["kbps"].get<double>(), 0);
  const std::string grade = (*figures)["grade"];
  EXPECT_TRUE(grade == "good" || grade == "fair" || grade == "poor") << grade;
  // accepted acks have no reply: every ack/error the client got answers another command
  for (const json& m : ws->all("ack")) EXPECT_NE(m.value("op", ""), "frame_ack");
  // the researcher's socket carries the participant's figures
  auto seen = watch->wait_type("stream", 30s);
  ASSERT_TRUE(seen.has_value());
  EXPECT_EQ((*seen)["session_id"], p.session_id);
  auto hb = ws->request({{"type", "heartbeat"}});
  ASSERT_TRUE(hb.has_value());
  EXPECT_EQ((*hb)["type"], "ack");
}

// Issue 19 "within limits the researcher sets per study": a study's
// stream_limits are checked (errors name the member), shown with the study,
// and bound the participant's adapted stream: on a fast local link the
// controller climbs to the study's maximum, not the server's (30 fps, q75).
TEST(LiveLab, AStudysStreamLimitsAreCheckedAndBoundTheParticipantsStream) {
  Lab lab(1.0);
  lab.add_environment("bench 1");
  const std::int64_t study = lab.add_study("score");
  const std::string path = "/api/studies/" + std::to_string(study);
  // bad input: the member is named, nothing changes
  struct Bad {
    json body;
    int status;
    std::string code, field;
  };
  for (const Bad& b : std::vector<Bad>{
           {json{{"stream_limits", {{"max_fps", 31}}}}, 422, "out_of_range",
            "stream_limits.max_fps"},
           {json{{"stream_limits", {{"min_quality", 5}}}}, 422, "out_of_range",
            "stream_limits.min_quality"},
           {json{{"stream_limits", {{"min_fps", 20}, {"max_fps", 12}}}}, 422, "out_of_range",
            "stream_limits.max_fps"},
           {json{{"stream_limits", {{"max_fps", 12.5}}}}, 400, "wrong_type",
            "stream_limits.max_fps"},
           {json{{"stream_limits", {{"fps", 12}}}}, 400, "unknown_field", "stream_limits.fps"},
           {json{{"stream_limits", "fast"}}, 400, "wrong_type", "stream_limits"}}) {
    Reply r = lab.researcher->patch(path, b.body);
    EXPECT_EQ(r.status, b.status) << b.body.dump() << " -> " << r.body;
    EXPECT_EQ(r.j()["error"].value("code", ""), b.code) << b.body.dump() << " -> " << r.body;
    EXPECT_EQ(r.j()["error"].value("field", ""), b.field) << b.body.dump() << " -> " << r.body;
  }
  Reply shown = lab.researcher->get(path);
  ASSERT_EQ(shown.status, 200);
  EXPECT_EQ(shown.j()["study"]["stream_limits"], json::object());  // the server's
  Reply set = lab.researcher->patch(
      path, json{{"stream_limits", {{"max_fps", 12}, {"min_quality", 20}, {"max_quality", 40}}}});
  ASSERT_EQ(set.status, 200) << set.body;
  EXPECT_EQ(set.j()["study"]["stream_limits"],
            (json{{"max_fps", 12}, {"min_quality", 20}, {"max_quality", 40}}));

  Participant p = lab.enter(study);
  auto ws = lab.connect(p.cookie);
  ASSERT_TRUE(ws);
  ASSERT_TRUE(ws->wait_type("session_start").has_value());
  ASSERT_EQ((*ws->request({{"type", "select_camera"}, {"camera", "head"}, {"fps", 30}}))["type"],
            "ack");
  // the head turns, every frame is acknowledged; the adaptation has
  // headroom here, so within ~6 s it reaches the study's maximum
  std::vector<json> figures;
  std::uint64_t acked = 0;
  int pan = 1, id = 1;
  for (int turn = 0; turn < 500; ++turn) {
    if (turn % 4 == 0) {
      ws->send(json{{"type", "head"}, {"id", id++}, {"pan_steps", pan}, {"tilt_steps", 0}});
      pan = -pan;
    }
    if (ws->binary_count(1) > acked) {
      acked = ws->binary_count(1);
      const std::vector<std::uint8_t> f = ws->latest_binary(1);
      ASSERT_GE(f.size(), 32u);
      const std::uint32_t seq = static_cast<std::uint32_t>(f[8]) | (f[9] << 8) | (f[10] << 16) |
                                (static_cast<std::uint32_t>(f[11]) << 24);
      ws->send(json{{"type", "frame_ack"}, {"id", id++}, {"camera", "head"}, {"seq", seq}});
    }
    figures = ws->all("stream");
    if (!figures.empty() && figures.back().value("quality", 0) == 40) break;
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_FALSE(figures.empty()) << "no stream event; frames " << acked;
  for (const json& m : figures) {
    EXPECT_LE(m["target_fps"].get<int>(), 12) << m.dump();
    EXPECT_GE(m["quality"].get<int>(), 20) << m.dump();
    EXPECT_LE(m["quality"].get<int>(), 40) << m.dump();
  }
  EXPECT_EQ(figures.back()["quality"], 40) << figures.back().dump();
  // the JPEGs are of that quality: far smaller than q75 frames (30-45 KB)
  EXPECT_LT(ws->latest_binary(1).size(), 28u * 1024);
}

}  // namespace
}  // namespace grasplab::lab
