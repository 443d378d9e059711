// Crash recovery (issue 17): the real `grasplab serve` in a child process on
// a fresh SQLite file, killed with SIGKILL in the middle of two sessions and
// with a participant waiting in the walk-in queue, then started again on the
// same file. After the restart: the file passes integrity_check, every
// demonstration the participant was told about is there, no session is left
// active (the lost ones are aborted with reason server_lost in their event
// log), the stale queue entry holds no environment, and the next
// participants get environments at once.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "../server/test_server.hpp"
#include "grasplab/core/eigen.hpp"
#include "grasplab/server/app.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/storage/sqlite_store.hpp"
#include "ws_test_client.hpp"

extern char** environ;

namespace grasplab::lab {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using server::testing::ApiClient;
using server::testing::Reply;
using testing::WsTestClient;
using namespace std::chrono_literals;

constexpr std::int64_t kSeed = 7;  // the twin scene below matches this environment seed

// `grasplab serve` as a child process; the port from its "listening" line.
class ServeProcess {
 public:
  explicit ServeProcess(const std::string& db) {
    int fds[2];
    if (pipe(fds) != 0) return;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    posix_spawn_file_actions_addclose(&fa, fds[0]);
    const std::string exe = std::string(GRASPLAB_BINARY_DIR) + "/server/grasplab";
    std::vector<std::string> args = {exe,        "serve",       "--db",        db,
                                     "--listen", "127.0.0.1:0", "--sim-speed", "2"};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int rc = posix_spawn(&pid_, exe.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    if (rc != 0) {
      pid_ = -1;
      close(fds[0]);
      ADD_FAILURE() << "cannot start " << exe;
      return;
    }
    out_ = fds[0];
    // bounded: the line comes once the environments' workers are up
    std::string text;
    const auto until = std::chrono::steady_clock::now() + 120s;
    const std::string marker = "listening on http://127.0.0.1:";
    while (std::chrono::steady_clock::now() < until) {
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, 500) <= 0) continue;
      char buf[512];
      const ssize_t n = ::read(out_, buf, sizeof buf);
      if (n <= 0) break;  // the child exited
      text.append(buf, static_cast<std::size_t>(n));
      const std::size_t at = text.find(marker);
      if (at != std::string::npos && text.find('\n', at) != std::string::npos) {
        port_ = static_cast<std::uint16_t>(std::stoi(text.substr(at + marker.size())));
        break;
      }
    }
    EXPECT_NE(port_, 0) << "no listening line from grasplab serve: " << text;
  }
  ~ServeProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      int status = 0;
      waitpid(pid_, &status, 0);
    }
    if (out_ >= 0) close(out_);
  }
  void kill9() {
    ASSERT_GT(pid_, 0);
    ASSERT_EQ(kill(pid_, SIGKILL), 0);
    int status = 0;
    ASSERT_EQ(waitpid(pid_, &status, 0), pid_);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
    pid_ = -1;
  }
  std::uint16_t port() const { return port_; }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  std::uint16_t port_ = 0;
};

std::string temp_dir() {
  fs::path p = fs::temp_directory_path() / ("grasplab_crash_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

struct Participant {
  std::unique_ptr<ApiClient> http;
  std::string cookie;
  std::int64_t queue_entry = 0;
  std::string queue_status;
};

// Through a one-time link into the walk-in queue (not yet entered).
Participant join(ApiClient& researcher, std::uint16_t port, std::int64_t study) {
  Participant p;
  Reply r = researcher.post("/api/studies/" + std::to_string(study) + "/links", json{{"count", 1}});
  EXPECT_EQ(r.status, 201) << r.body;
  const std::string token = r.j()["links"][0]["token"];
  p.http = std::make_unique<ApiClient>(port);
  r = p.http->post("/api/participant/enter", json{{"token", token}});
  EXPECT_EQ(r.status, 201) << r.body;
  p.http->csrf = r.j().value("csrf_token", "");
  p.cookie = "grasplab_session=" + p.http->http.cookies()["grasplab_session"];
  r = p.http->post("/api/studies/" + std::to_string(study) + "/queue", json::object());
  EXPECT_EQ(r.status, 201) << r.body;
  p.queue_entry = r.j()["queue"].value("entry_id", std::int64_t{0});
  p.queue_status = r.j()["queue"].value("status", "");
  return p;
}

std::int64_t enter(Participant& p, std::int64_t study) {
  Reply r = p.http->post("/api/studies/" + std::to_string(study) + "/enter", json::object());
  EXPECT_EQ(r.status, 201) << r.body;
  return r.status == 201 ? r.j()["session"]["id"].get<std::int64_t>() : 0;
}

json pose_json(const Eigen::Isometry3d& pose) {
  const Pose p = to_pose(pose, "base_link");
  return {{"position", {{"x", p.position.x}, {"y", p.position.y}, {"z", p.position.z}}},
          {"orientation",
           {{"w", p.orientation.w},
            {"x", p.orientation.x},
            {"y", p.orientation.y},
            {"z", p.orientation.z}}}};
}

// Waits `seconds` of simulated time (heartbeats carry it); bounded.
void wait_sim(WsTestClient& ws, double seconds) {
  auto t = [&] {
    auto r = ws.request({{"type", "heartbeat"}});
    return r ? r->value("sim_time", 0.0) : -1.0;
  };
  const double t0 = t();
  for (int i = 0; i < 3000 && t() < t0 + seconds; ++i) std::this_thread::sleep_for(20ms);
}

void move(WsTestClient& ws, sim::Arm arm, const Eigen::Isometry3d& pose, double seconds) {
  json c = pose_json(pose);
  c["type"] = "set_gripper_target";
  c["arm"] = std::string(sim::arm_name(arm));
  auto r = ws.request(c);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ((*r)["type"], "ack") << r->dump();
  wait_sim(ws, seconds);
}

TEST(CrashRecovery, AfterSigkillTheLabComesBackCleanAndTheNextParticipantGetsAnEnvironment) {
  const std::string dir = temp_dir();
  const std::string db = dir + "/lab.db";
  ASSERT_TRUE(server::create_user_in_db(db, "researcher", "r@example.org", "researcher",
                                        "correct horse battery", server::KdfStrength::min)
                  .ok());
  std::int64_t study = 0, demo_id = 0, s1 = 0, s2 = 0, waiting_entry = 0;
  std::string waiting_cookie, waiting_csrf;
  {
    ServeProcess serve(db);
    ASSERT_NE(serve.port(), 0);
    ApiClient researcher(serve.port());
    ASSERT_EQ(researcher.login("researcher", "correct horse battery").status, 200);
    for (const char* name : {"bench 1", "bench 2"}) {
      Reply r = researcher.post("/api/environments", json{{"name", name}, {"seed", kSeed}});
      ASSERT_EQ(r.status, 201) << r.body;
    }
    // the workers of new environments start on first use
    Reply r = researcher.post("/api/studies", json{{"name", "crash study"},
                                                   {"status", "active"},
                                                   {"anonymous_allowed", true},
                                                   {"repeatable", true},
                                                   {"session_length_s", 600}});
    ASSERT_EQ(r.status, 201) << r.body;
    study = r.j()["study"]["id"];

    Participant a = join(researcher, serve.port(), study);
    ASSERT_EQ(a.queue_status, "assigned");
    s1 = enter(a, study);
    Participant b = join(researcher, serve.port(), study);
    ASSERT_EQ(b.queue_status, "assigned");
    s2 = enter(b, study);
    Participant c = join(researcher, serve.port(), study);
    ASSERT_EQ(c.queue_status, "waiting");  // both environments are taken
    waiting_entry = c.queue_entry;

    // the first participant picks up the ball: the demonstration is
    // acknowledged (pickup_succeeded carries its id after the commit)
    WsTestClient::Options o;
    o.cookie = a.cookie;
    o.origin = "http://127.0.0.1:" + std::to_string(serve.port());
    int status = 0;
    auto ws = WsTestClient::connect(serve.port(), o, &status);
    ASSERT_TRUE(ws) << "upgrade refused with " << status;
    ASSERT_TRUE(ws->wait_type("session_start").has_value());
    sim::EnvironmentConfig cfg;
    cfg.seed = kSeed;
    auto twin = sim::Environment::create(cfg);
    ASSERT_TRUE(twin.ok());
    auto plan = sim::top_down_grasp_for(**twin, "ball");
    ASSERT_TRUE(plan.ok());
    const sim::Arm arm = plan->arm;
    const double top_z = (*twin)->config().table.top_z;
    twin->reset();
    auto g = ws->request(
        {{"type", "gripper"}, {"arm", std::string(sim::arm_name(arm))}, {"action", "open"}});
    ASSERT_TRUE(g.has_value());
    Eigen::Isometry3d pre = plan->grasp;
    pre.translation() -= plan->grasp.linear().col(0) * plan->approach_distance;
    Eigen::Isometry3d high = pre;
    high.translation().z() = std::max(pre.translation().z(), top_z + 0.35);
    move(*ws, arm, high, 2.5);
    move(*ws, arm, pre, 1.5);
    move(*ws, arm, plan->grasp, 1.5);
    g = ws->request(
        {{"type", "gripper"}, {"arm", std::string(sim::arm_name(arm))}, {"action", "close"}});
    ASSERT_TRUE(g.has_value());
    wait_sim(*ws, 1.0);
    Eigen::Isometry3d up = plan->grasp;
    up.translation().z() += plan->lift_height;
    move(*ws, arm, up, 1.5);
    auto pickup = ws->wait_type("pickup_succeeded", 60s);
    ASSERT_TRUE(pickup.has_value());
    ASSERT_TRUE((*pickup)["demonstration_id"].is_number_integer()) << pickup->dump();
    demo_id = (*pickup)["demonstration_id"];

    // mid-session, with a participant waiting: the process dies
    waiting_cookie = c.cookie;
    waiting_csrf = c.http->csrf;
    serve.kill9();
  }

  // the file as the dead process left it
  {
    auto store = storage::open_sqlite_store(db);
    ASSERT_TRUE(store.ok()) << store.error().to_string();
    auto integrity = (*store)->integrity_check();
    ASSERT_TRUE(integrity.ok()) << integrity.error().to_string();
    EXPECT_EQ(*integrity, "ok");
    auto d = (*store)->demonstrations().get(demo_id);
    ASSERT_TRUE(d.ok()) << "acknowledged demonstration " << demo_id << ": "
                        << d.error().to_string();
    EXPECT_GT(d->cloud.points.size(), 50u);
  }

  ServeProcess again(db);
  ASSERT_NE(again.port(), 0);
  {
    auto store = storage::open_sqlite_store(db);
    ASSERT_TRUE(store.ok());
    auto sessions = (*store)->sessions().list_by_study(study, 0, 100);
    ASSERT_TRUE(sessions.ok());
    ASSERT_EQ(sessions->size(), 2u);
    for (const storage::ParticipantSession& s : *sessions) {
      EXPECT_EQ(s.status, storage::SessionStatus::aborted) << "session " << s.id;
      EXPECT_TRUE(s.ended_at_ms.has_value());
      auto log = (*store)->events().list_session(s.id, 0, 10'000);
      ASSERT_TRUE(log.ok());
      ASSERT_FALSE(log->empty());
      const storage::Event& last = log->back();
      EXPECT_EQ(last.type, "session_end");
      EXPECT_EQ(json::parse(last.payload_json).value("reason", ""), "server_lost");
    }
    // the first session's pickup is in its stored measures
    auto first = (*store)->sessions().get(s1);
    ASSERT_TRUE(first.ok());
    EXPECT_EQ(first->measures.successful_pickups, 1);
    auto gone = (*store)->schedule().get_queue_entry(waiting_entry);
    ASSERT_TRUE(gone.ok());
    EXPECT_EQ(gone->status, storage::QueueStatus::left);  // holds no environment
    EXPECT_TRUE((*store)->demonstrations().get(demo_id).ok());
  }
  (void)s2;

  // the waiting participant comes back (their login survived the restart):
  // their old entry is gone, a new one gets an environment at once
  ApiClient c(again.port());
  c.http.cookies()["grasplab_session"] =
      waiting_cookie.substr(std::string("grasplab_session=").size());
  c.csrf = waiting_csrf;
  Reply q = c.get("/api/queue/" + std::to_string(waiting_entry));
  ASSERT_EQ(q.status, 200) << q.body;
  EXPECT_EQ(q.j()["queue"]["status"], "left");
  q = c.post("/api/studies/" + std::to_string(study) + "/queue", json::object());
  ASSERT_EQ(q.status, 201) << q.body;
  EXPECT_EQ(q.j()["queue"]["status"], "assigned") << q.body;
  Reply e = c.post("/api/studies/" + std::to_string(study) + "/enter", json::object());
  ASSERT_EQ(e.status, 201) << e.body;
  // and so does a new one, on the other environment
  ApiClient researcher(again.port());
  ASSERT_EQ(researcher.login("researcher", "correct horse battery").status, 200);
  Participant d = join(researcher, again.port(), study);
  EXPECT_EQ(d.queue_status, "assigned");
  EXPECT_NE(enter(d, study), 0);
  // their live session starts (the environment's worker is free again)
  WsTestClient::Options o;
  o.cookie = d.cookie;
  o.origin = "http://127.0.0.1:" + std::to_string(again.port());
  int status = 0;
  auto ws = WsTestClient::connect(again.port(), o, &status);
  ASSERT_TRUE(ws) << "upgrade refused with " << status;
  EXPECT_TRUE(ws->wait_type("session_start").has_value());
  std::error_code ec;
  fs::remove_all(dir, ec);
}

}  // namespace
}  // namespace grasplab::lab
