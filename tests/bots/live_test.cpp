// Against the real server in this process (LabServer on 127.0.0.1:0, a
// fresh SQLite file): a WebSocket session as a browser has it, and a short
// crowd run of expert and novice bots through the public protocol only.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include <nlohmann/json.hpp>

#include "grasplab/bots/bot.hpp"
#include "grasplab/bots/crowd.hpp"
#include "grasplab/bots/lab_api.hpp"
#include "grasplab/bots/lab_host.hpp"
#include "grasplab/bots/ws_client.hpp"
#include "grasplab/live/binary_frames.hpp"
#include "grasplab/storage/sqlite_store.hpp"

namespace grasplab::bots {
namespace {

using json = nlohmann::json;
using Steady = std::chrono::steady_clock;

std::unique_ptr<LabHost> start_host(double speed = 1.0) {
  LabHostOptions o;
  o.sim_speed = speed;
  Result<std::unique_ptr<LabHost>> h = LabHost::start(o);
  EXPECT_TRUE(h.ok()) << (h.ok() ? "" : h.error().to_string());
  return h.ok() ? std::move(*h) : nullptr;
}

// A researcher's study with one environment and `links` one-time links.
struct Study {
  std::int64_t id = 0;
  std::vector<std::string> tokens;
};
Study make_study(LabHost& host, int links, int environments = 1) {
  LabApi r(host.endpoint());
  EXPECT_TRUE(r.login(host.researcher_username(), host.researcher_password()).ok());
  Study s;
  Result<ApiReply> st = r.call("POST", "/api/studies",
                               {{"name", "ws test"},
                                {"session_length_s", 60},
                                {"anonymous_allowed", true},
                                {"status", "active"}});
  EXPECT_TRUE(st.ok()) << (st.ok() ? "" : st.error().to_string());
  if (!st) return s;
  s.id = st->body["study"]["id"].get<std::int64_t>();
  for (int i = 0; i < environments; ++i)
    EXPECT_TRUE(r.call("POST", "/api/environments",
                       {{"name", "env" + std::to_string(i + 1)}, {"seed", i + 1}})
                    .ok());
  Result<ApiReply> l =
      r.call("POST", "/api/studies/" + std::to_string(s.id) + "/links", {{"count", links}});
  EXPECT_TRUE(l.ok());
  if (l)
    for (const json& t : l->body["links"]) s.tokens.push_back(t["token"].get<std::string>());
  return s;
}

// Reads messages until one matches (bounded).
template <class Pred>
std::optional<WsMessage> wait_for(WsClient& ws, Pred pred, double seconds = 20) {
  const auto until = Steady::now() + std::chrono::duration<double>(seconds);
  while (Steady::now() < until) {
    std::optional<WsMessage> m = ws.next(100);
    if (m && pred(*m)) return m;
    if (!m && !ws.is_open()) return std::nullopt;
  }
  return std::nullopt;
}

bool is_type(const WsMessage& m, const std::string& type) {
  if (m.binary) return false;
  json j = json::parse(m.text, nullptr, false);
  return j.is_object() && j.value("type", "") == type;
}

TEST(LiveSession, AParticipantConnectsAndReceivesFramesCloudsAndReplies) {
  std::unique_ptr<LabHost> host = start_host();
  ASSERT_TRUE(host);
  Study study = make_study(*host, 1);
  ASSERT_EQ(study.tokens.size(), 1u);
  LabApi p(host->endpoint());
  Result<std::int64_t> sid = p.enter_link(study.tokens[0]);
  ASSERT_TRUE(sid.ok()) << sid.error().to_string();
  EXPECT_EQ(*sid, study.id);
  Result<EnteredSession> s = p.join_study(study.id, 30);
  ASSERT_TRUE(s.ok()) << s.error().to_string();
  EXPECT_GT(s->session_id, 0);

  // the upgrade is authenticated and Origin-checked
  {
    WsOptions anon;
    anon.endpoint = host->endpoint();
    Result<std::unique_ptr<WsClient>> refused = WsClient::connect(anon);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.error().code, "upgrade_refused");
    EXPECT_NE(refused.error().message.find("401"), std::string::npos) << refused.error().message;
    WsOptions foreign;
    foreign.endpoint = host->endpoint();
    foreign.cookie = p.cookie_header();
    foreign.origin = "http://evil.example";
    refused = WsClient::connect(foreign);
    ASSERT_FALSE(refused.ok());
    EXPECT_NE(refused.error().message.find("403"), std::string::npos) << refused.error().message;
  }

  WsOptions o;
  o.endpoint = host->endpoint();
  o.cookie = p.cookie_header();
  Result<std::unique_ptr<WsClient>> c = WsClient::connect(o);
  ASSERT_TRUE(c.ok()) << c.error().to_string();
  WsClient& ws = **c;
  std::optional<WsMessage> start =
      wait_for(ws, [](const WsMessage& m) { return is_type(m, "session_start"); });
  ASSERT_TRUE(start.has_value());
  json j = json::parse(start->text);
  EXPECT_EQ(j["protocol"], "grasplab.v1");
  EXPECT_EQ(j["session_id"], s->session_id);

  ASSERT_TRUE(ws.send_text(R"({"type":"select_camera","id":1,"camera":"head","fps":30})").ok());
  std::optional<WsMessage> ack = wait_for(ws, [](const WsMessage& m) { return is_type(m, "ack"); });
  ASSERT_TRUE(ack.has_value());
  EXPECT_EQ(json::parse(ack->text)["id"], 1);
  // a camera frame and the object clouds, decoded with the protocol's codecs
  bool camera = false, clouds = false;
  wait_for(ws, [&](const WsMessage& m) {
    if (!m.binary) return false;
    Result<live::FrameHeader> h = live::decode_frame_header(m.data);
    EXPECT_TRUE(h.ok());
    if (!h) return false;
    if (h->kind == live::FrameKind::kCameraJpeg) {
      Result<std::span<const std::uint8_t>> jpeg = live::decode_camera_frame(m.data);
      EXPECT_TRUE(jpeg.ok());
      if (jpeg) {
        EXPECT_GT(jpeg->size(), 1000u);
        EXPECT_EQ((*jpeg)[0], 0xFF);
        EXPECT_EQ((*jpeg)[1], 0xD8);
      }
      camera = true;
    } else {
      Result<std::vector<live::FrameObject>> objs = live::decode_cloud_frame(m.data);
      EXPECT_TRUE(objs.ok());
      if (objs) {
        EXPECT_GE(objs->size(), 3u);
      }
      clouds = true;
    }
    return camera && clouds;
  });
  EXPECT_TRUE(camera);
  EXPECT_TRUE(clouds);

  // bad input gets an error naming the operation and field; the session goes on
  ASSERT_TRUE(ws.send_text(R"({"type":"head","id":7,"pan_steps":9,"tilt_steps":0})").ok());
  std::optional<WsMessage> err =
      wait_for(ws, [](const WsMessage& m) { return is_type(m, "error"); });
  ASSERT_TRUE(err.has_value());
  json e = json::parse(err->text);
  EXPECT_EQ(e["op"], "head");
  EXPECT_EQ(e["id"], 7);
  EXPECT_EQ(e["field"], "pan_steps");
  ASSERT_TRUE(ws.send_text(R"({"type":"heartbeat","id":8})").ok());
  std::optional<WsMessage> hb = wait_for(
      ws, [](const WsMessage& m) { return is_type(m, "ack") && json::parse(m.text)["id"] == 8; });
  ASSERT_TRUE(hb.has_value());
  EXPECT_TRUE(json::parse(hb->text).contains("sim_time"));

  // finishing ends the live session: session_end, then close code 4000
  Result<ApiReply> fin = p.call("POST", "/api/me/finish", {{"study_id", study.id}});
  ASSERT_TRUE(fin.ok()) << fin.error().to_string();
  std::optional<WsMessage> end =
      wait_for(ws, [](const WsMessage& m) { return is_type(m, "session_end"); });
  ASSERT_TRUE(end.has_value());
  for (int i = 0; i < 100 && ws.is_open(); ++i) (void)ws.next(50);
  EXPECT_FALSE(ws.is_open());
  EXPECT_EQ(ws.close_code(), 4000);
}

TEST(Crowd, ShortRunRecordsLabelledDemonstrationsExpertsBeatNovicesConditionsBalance) {
  std::unique_ptr<LabHost> host = start_host(1.0);
  ASSERT_TRUE(host);
  CrowdOptions o;
  o.endpoint = host->endpoint();
  o.researcher_username = host->researcher_username();
  o.researcher_password = host->researcher_password();
  o.study_name = "crowd test";
  // bounded in work, not wall time: each bot makes 4 grasp attempts and
  // finishes (the session length only bounds a bot that gets stuck), so a
  // loaded machine takes longer but measures the same thing
  o.session_length_s = 420;
  o.attempts_per_bot = 4;
  o.participants = 6;
  o.environments = 3;
  o.profiles = {Profile::kExpert, Profile::kNovice};
  o.seed = 5;
  o.max_minutes = 9;  // under ctest's 600 s
  o.log = [](const std::string& s) {
    const double t = std::chrono::duration<double>(Steady::now().time_since_epoch()).count();
    std::fprintf(stderr, "[%.1f] %s\n", std::fmod(t, 1000.0), s.c_str());
  };
  Result<CrowdReport> r = run_crowd(o);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  std::printf("%s", r->text().c_str());
  ASSERT_EQ(r->bots.size(), 6u);
  for (const BotReport& b : r->bots) {
    EXPECT_TRUE(b.status.ok()) << b.name << ": " << b.status.error().to_string();
    EXPECT_GT(b.counters.frames, 0u) << b.name;
    EXPECT_GT(b.counters.clouds, 0u) << b.name;
    // well-behaved bots cause no protocol errors
    EXPECT_EQ(b.counters.protocol_errors, 0) << b.name;
    for (const std::string& e : b.counters.error_samples) ADD_FAILURE() << b.name << ": " << e;
  }
  EXPECT_EQ(r->protocol_errors, 0);
  // balanced conditions: 3 conditions x 2 participants
  ASSERT_EQ(r->assignments.size(), 3u);
  for (const auto& [cid, n] : r->assignments) EXPECT_EQ(n, 2) << "condition " << cid;
  // demonstrations were stored, and labelled
  EXPECT_GE(r->demonstrations, 3);
  EXPECT_GE(r->labelled_demonstrations, r->demonstrations - 6);
  EXPECT_GE(r->labelled_demonstrations, 1);
  auto store = storage::open_sqlite_store(host->db_path());
  ASSERT_TRUE(store.ok());
  storage::DemonstrationFilter f;
  f.study_id = r->study_id;
  f.only_labelled = true;
  Result<std::int64_t> labelled = (*store)->demonstrations().count(f);
  ASSERT_TRUE(labelled.ok());
  EXPECT_EQ(*labelled, r->labelled_demonstrations);
  // experts clearly above novices
  const ProfileSummary* expert = nullptr;
  const ProfileSummary* novice = nullptr;
  for (const ProfileSummary& p : r->profiles) {
    if (p.profile == Profile::kExpert) expert = &p;
    if (p.profile == Profile::kNovice) novice = &p;
  }
  ASSERT_TRUE(expert && novice);
  EXPECT_EQ(expert->bots, 3);
  EXPECT_EQ(novice->bots, 3);
  EXPECT_GE(expert->pickups_ok, 3);
  EXPECT_GE(expert->success_rate(), 0.5);
  // 12 attempts a profile: on a quiet machine experts succeed ~75 %, novices
  // ~20 %, and load lowers both; a margin on top of "above" would be a claim
  // these few attempts cannot carry (sd of the difference ~0.17)
  EXPECT_GT(expert->success_rate(), novice->success_rate());
  EXPECT_GT(expert->demos_per_bot_hour(), novice->demos_per_bot_hour());
}

}  // namespace
}  // namespace grasplab::bots
