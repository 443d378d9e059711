// Researcher-page routes (server/src/app_research.cpp): a real server, a real
// SQLite file seeded through the storage API, requests over HTTP.
#include <cstring>

#include "test_server.hpp"

namespace grasplab::server::testing {
namespace {

// Seeds a study with one condition, environment, participant session, two
// demonstrations (one labelled "cup" with an image), events, a model, a
// merge pair and a learning run. Ids are returned for the assertions.
struct Seeded {
  std::int64_t study = 0, condition = 0, session = 0, demo_cup = 0, demo_other = 0;
  std::int64_t user = 0, model = 0, pair = 0, run = 0;
};

Seeded seed(TestServer& srv) {
  Seeded s;
  auto db = srv.open_db();
  storage::NewStudy st;
  st.name = "research study";
  st.status = storage::StudyStatus::active;
  s.study = db->studies().create_study(st).value().id;
  s.condition = db->studies()
                    .create_condition({s.study, "full", storage::FeedbackLevel::full, "default"})
                    .value()
                    .id;
  storage::NewEnvironment env;
  env.name = "lab-r";
  const auto env_id = db->environments().create(env).value().id;
  s.user = srv.make_user("crowd_one", "participant");
  storage::NewParticipantSession ps;
  ps.user_id = s.user;
  ps.study_id = s.study;
  ps.condition_id = s.condition;
  ps.environment_id = env_id;
  ps.started_at_ms = 1000;
  s.session = db->sessions().start(ps).value().id;
  for (int i = 0; i < 3; ++i) {
    storage::NewEvent e;
    e.session_id = s.session;
    e.time_ms = 2000 + i;
    e.type = i == 1 ? "pickup_succeeded" : "command.gripper";
    e.payload_json = R"({"n":)" + std::to_string(i) + "}";
    EXPECT_TRUE(db->events().append(e).ok());
  }
  auto demo = [&](std::optional<std::string> label, bool image) {
    storage::NewDemonstration d;
    d.session_id = s.session;
    d.time_ms = 3000;
    d.label = label;
    d.gripper_pose.position = {0.6, -0.1, 0.9};
    d.left_finger = {5, 3, std::vector<float>(15, 0.5f)};
    d.right_finger = {5, 3, std::vector<float>(15, 0.25f)};
    d.cloud.frame = "base_link";
    for (int i = 0; i < 100; ++i)
      d.cloud.points.push_back(
          {0.5f + 0.001f * i, 0.1f, 0.75f + 0.0005f * i, 200, static_cast<std::uint8_t>(i), 10});
    if (image) d.head_image_jpeg = {0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x10, 0xFF, 0xD9};
    return db->demonstrations().add(d).value();
  };
  s.demo_cup = demo(std::string("cup"), true);
  s.demo_other = demo(std::nullopt, false);
  storage::NewObjectModel m;
  m.label = "cup";
  m.cloud.frame = "model";
  m.cloud.points = {{0, 0, 0, 1, 2, 3}, {0.01f, 0.02f, 0.03f, 4, 5, 6}};
  s.model = db->models().create_model(m).value().summary.id;
  storage::NewMergePair p;
  p.a = {storage::CloudKind::demonstration, s.demo_cup};
  p.b = {storage::CloudKind::model, s.model};
  p.metrics_json = R"({"overlap":0.8})";
  // the registration of b onto a: a quarter turn about z, then 1 / -2 / 3 cm
  p.b_to_a = Pose{{0.01, -0.02, 0.03}, {0.7071067811865476, 0, 0, 0.7071067811865476}, "base_link"};
  s.pair = db->models().add_merge_pair(p).value().id;
  storage::NewLearningRun run;
  run.kind = "build_models";
  s.run = db->runs().create(run).value().id;
  EXPECT_TRUE(db->runs()
                  .finish(s.run, storage::RunStatus::succeeded, 5000, "# report\nok", {1, 2, 3, 4})
                  .ok());
  return s;
}

std::uint32_t u32(const std::string& b, std::size_t off) {
  std::uint32_t v;
  std::memcpy(&v, b.data() + off, 4);
  return v;
}
std::int16_t i16(const std::string& b, std::size_t off) {
  std::int16_t v;
  std::memcpy(&v, b.data() + off, 2);
  return v;
}
float f32(const std::string& b, std::size_t off) {
  float v;
  std::memcpy(&v, b.data() + off, 4);
  return v;
}

class ResearchRoutesTest : public ServerTest {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    ids = seed(srv);
    r = srv.signed_in("res_a", "researcher");
  }
  Seeded ids;
  std::unique_ptr<ApiClient> r;
};

TEST_F(ResearchRoutesTest, SessionAndItsEventLogInAppendOrderWithPaging) {
  auto s = r->get("/api/sessions/" + std::to_string(ids.session));
  ASSERT_EQ(s.status, 200) << s.body;
  EXPECT_EQ(s.j()["session"]["condition"]["feedback"], "full");
  auto ev = r->get("/api/sessions/" + std::to_string(ids.session) + "/events?limit=2");
  ASSERT_EQ(ev.status, 200) << ev.body;
  auto events = ev.j()["events"];
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0]["payload"]["n"], 0);  // payload is JSON, not a string
  EXPECT_EQ(events[1]["type"], "pickup_succeeded");
  auto rest = r->get("/api/sessions/" + std::to_string(ids.session) +
                     "/events?after_id=" + std::to_string(events[1]["id"].get<std::int64_t>()));
  ASSERT_EQ(rest.j()["events"].size(), 1u);
  EXPECT_EQ(rest.j()["events"][0]["payload"]["n"], 2);
  auto study = r->get("/api/studies/" + std::to_string(ids.study) + "/event-log");
  EXPECT_EQ(study.j()["events"].size(), 3u);
}

TEST_F(ResearchRoutesTest, EventLogLimitsAndUnknownIdsAreErrors) {
  auto big = r->get("/api/sessions/" + std::to_string(ids.session) + "/events?limit=1001");
  EXPECT_EQ(big.status, 422);
  EXPECT_EQ(big.error_field(), "limit");
  EXPECT_EQ(r->get("/api/sessions/" + std::to_string(ids.session) + "/events?after_id=x").status,
            400);
  EXPECT_EQ(r->get("/api/sessions/999/events").status, 404);
  EXPECT_EQ(r->get("/api/studies/999/event-log").status, 404);
}

TEST_F(ResearchRoutesTest, DemonstrationFiltersByLabelParticipantAndCondition) {
  auto all = r->get("/api/demonstrations?study_id=" + std::to_string(ids.study));
  ASSERT_EQ(all.status, 200) << all.body;
  EXPECT_EQ(all.j()["demonstrations"].size(), 2u);
  EXPECT_NEAR(all.j()["demonstrations"][0]["gripper_pose"]["position"]["x"].get<double>(), 0.6,
              1e-9);
  auto cup = r->get("/api/demonstrations?label=cup");
  ASSERT_EQ(cup.j()["demonstrations"].size(), 1u);
  EXPECT_EQ(cup.j()["demonstrations"][0]["id"], ids.demo_cup);
  EXPECT_EQ(r->get("/api/demonstrations?user_id=" + std::to_string(ids.user))
                .j()["demonstrations"]
                .size(),
            2u);
  EXPECT_EQ(r->get("/api/demonstrations?condition_id=999").j()["demonstrations"].size(), 0u);
  EXPECT_EQ(r->get("/api/demonstrations?study_id=0").status, 422);
  EXPECT_EQ(r->get("/api/demonstrations?limit=0").error_field(), "limit");
  EXPECT_EQ(r->get("/api/demonstrations?label=" + std::string(101, 'a')).error_field(), "label");
}

TEST_F(ResearchRoutesTest, DemonstrationCloudIsACompactBinaryFrameThatRoundTrips) {
  auto c = r->get("/api/demonstrations/" + std::to_string(ids.demo_cup) + "/cloud");
  ASSERT_EQ(c.status, 200);
  EXPECT_EQ(c.header("content-type"), "application/octet-stream");
  const std::string& b = c.body;
  ASSERT_EQ(b.size(), 32u + 2 + 2 + 4 + 12 + 100u * 9);
  EXPECT_EQ(b.substr(0, 4), "GLBF");
  EXPECT_EQ(b[5], 2);                    // kind: clouds
  EXPECT_EQ(u32(b, 28), b.size() - 32);  // payload length
  EXPECT_EQ(u32(b, 36), 100u);           // n points
  const float ox = f32(b, 40), oz = f32(b, 48);
  EXPECT_NEAR(ox, 0.5f + 0.0495f, 1e-5);  // bounding-box centre
  // the last point: x = 0.599, z = 0.7995 within a millimetre
  const std::size_t pos = 52, last = pos + 99 * 6;
  EXPECT_NEAR(ox + i16(b, last) / 1000.0, 0.599, 0.0011);
  EXPECT_NEAR(oz + i16(b, last + 4) / 1000.0, 0.7995, 0.0011);
  const std::size_t colours = pos + 100 * 6;
  EXPECT_EQ(static_cast<unsigned char>(b[colours + 99 * 3 + 1]), 99);
  auto m = r->get("/api/models/" + std::to_string(ids.model) + "/cloud");
  ASSERT_EQ(m.status, 200);
  EXPECT_EQ(u32(m.body, 36), 2u);
  EXPECT_EQ(r->get("/api/demonstrations/999/cloud").status, 404);
}

TEST_F(ResearchRoutesTest, HeadImageIsServedAsJpegAndMissingImageIs404) {
  auto img = r->get("/api/demonstrations/" + std::to_string(ids.demo_cup) + "/image");
  ASSERT_EQ(img.status, 200);
  EXPECT_EQ(img.header("content-type"), "image/jpeg");
  EXPECT_EQ(static_cast<unsigned char>(img.body[0]), 0xFF);
  EXPECT_EQ(static_cast<unsigned char>(img.body[1]), 0xD8);
  auto none = r->get("/api/demonstrations/" + std::to_string(ids.demo_other) + "/image");
  EXPECT_EQ(none.status, 404);
  EXPECT_EQ(none.error_field(), "image");
}

TEST_F(ResearchRoutesTest, LearningRunsListDetailAndReportDownload) {
  auto list = r->get("/api/learning/runs");
  ASSERT_EQ(list.status, 200);
  ASSERT_EQ(list.j()["runs"].size(), 1u);
  EXPECT_EQ(list.j()["runs"][0]["status"], "succeeded");
  EXPECT_FALSE(list.j()["runs"][0].contains("report_text"));
  auto one = r->get("/api/learning/runs/" + std::to_string(ids.run));
  EXPECT_EQ(one.j()["run"]["report_text"], "# report\nok");
  auto blob = r->get("/api/learning/runs/" + std::to_string(ids.run) + "/report");
  ASSERT_EQ(blob.status, 200);
  EXPECT_EQ(blob.body, std::string("\x01\x02\x03\x04", 4));
  EXPECT_EQ(r->get("/api/learning/runs?limit=501").status, 422);
  auto models = r->get("/api/models");
  ASSERT_EQ(models.j()["models"].size(), 1u);
  EXPECT_EQ(models.j()["models"][0]["point_count"], 2);
}

TEST_F(ResearchRoutesTest, MergePairIsLabelledByAResearcherAndLeavesThePendingList) {
  auto pending = r->get("/api/merge-pairs?label=unknown");
  ASSERT_EQ(pending.status, 200);
  ASSERT_EQ(pending.j()["merge_pairs"].size(), 1u);
  auto p = pending.j()["merge_pairs"][0];
  EXPECT_EQ(p["a"]["cloud_path"], "/api/demonstrations/" + std::to_string(ids.demo_cup) + "/cloud");
  EXPECT_EQ(p["b"]["kind"], "model");
  EXPECT_EQ(p["metrics"]["overlap"], 0.8);
  // the stored transform: pose and the 4x4 row-major matrix p_a = M [p_b; 1]
  ASSERT_TRUE(p["b_to_a"].is_object()) << p.dump();
  EXPECT_EQ(p["b_to_a"]["frame"], "base_link");
  EXPECT_DOUBLE_EQ(p["b_to_a"]["position"]["y"].get<double>(), -0.02);
  EXPECT_DOUBLE_EQ(p["b_to_a"]["orientation"]["z"].get<double>(), 0.7071067811865476);
  const std::vector<double> expected = {0, -1, 0, 0.01, 1, 0, 0, -0.02, 0, 0, 1, 0.03, 0, 0, 0, 1};
  ASSERT_EQ(p["b_to_a"]["matrix"].size(), 16u);
  for (std::size_t i = 0; i < 16; ++i)
    EXPECT_NEAR(p["b_to_a"]["matrix"][i].get<double>(), expected[i], 1e-12) << "element " << i;
  const std::string path = "/api/merge-pairs/" + std::to_string(ids.pair) + "/label";
  auto bad = r->post(path, json{{"label", "maybe"}});
  EXPECT_EQ(bad.status, 422);
  EXPECT_EQ(bad.error_field(), "label");
  EXPECT_EQ(r->post(path, json{{"label", "yes"}, {"extra", 1}}).status, 400);
  auto ok = r->post(path, json{{"label", "yes"}});
  ASSERT_EQ(ok.status, 200) << ok.body;
  EXPECT_EQ(ok.j()["merge_pair"]["label"], "yes");
  EXPECT_EQ(ok.j()["merge_pair"]["source"], "researcher");
  EXPECT_EQ(r->get("/api/merge-pairs?label=unknown").j()["merge_pairs"].size(), 0u);
  EXPECT_EQ(r->get("/api/merge-pairs?label=yes").j()["merge_pairs"].size(), 1u);
  EXPECT_EQ(r->get("/api/merge-pairs?label=perhaps").status, 422);
  EXPECT_EQ(r->post("/api/merge-pairs/999/label", json{{"label", "no"}}).status, 404);
  // stored: a second connection reads the label back
  auto db = srv.open_db();
  EXPECT_EQ(db->models().get_merge_pair(ids.pair).value().label, storage::MergeLabel::yes);
}

TEST_F(ResearchRoutesTest, MergePairWithoutTransformSaysSoWithNull) {
  // a pair stored without a registration (as rows from before schema v5 read)
  auto db = srv.open_db();
  storage::NewMergePair p;
  p.a = {storage::CloudKind::demonstration, ids.demo_cup};
  p.b = {storage::CloudKind::demonstration, ids.demo_other};
  const auto id = db->models().add_merge_pair(p).value().id;
  auto one = r->get("/api/merge-pairs/" + std::to_string(id));
  ASSERT_EQ(one.status, 200) << one.body;
  ASSERT_TRUE(one.j()["merge_pair"].contains("b_to_a"));
  EXPECT_TRUE(one.j()["merge_pair"]["b_to_a"].is_null());
}

TEST_F(ResearchRoutesTest, ParticipantsCannotReadResearchData) {
  auto p = srv.signed_in("part_a", "participant");
  auto reply = p->get("/api/demonstrations/" + std::to_string(ids.demo_cup) + "/cloud");
  EXPECT_EQ(reply.status, 403);
  EXPECT_EQ(
      p->post("/api/merge-pairs/" + std::to_string(ids.pair) + "/label", json{{"label", "no"}})
          .status,
      403);
}

}  // namespace
}  // namespace grasplab::server::testing
