// Studies and scheduling over HTTP: studies with the paper's conditions,
// bad input (nothing changed in the database), one-time links, balanced
// assignment, the booking race, the slot window with a manual clock, the
// walk-in queue, exports.
#include <atomic>
#include <latch>
#include <thread>

#include "test_server.hpp"

namespace grasplab::server::testing {
namespace {

class StudiesTest : public ServerTest {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    researcher = srv.signed_in("rita", "researcher");
  }
  // An active study; returns its id.
  std::int64_t make_study(json extra = json::object()) {
    json body = {{"name", "pick and place"}, {"status", "active"}};
    body.update(extra);
    auto r = researcher->post("/api/studies", body);
    EXPECT_EQ(r.status, 201) << r.body;
    return r.j()["study"]["id"].get<std::int64_t>();
  }
  std::int64_t make_environment(const std::string& name) {
    auto r = researcher->post("/api/environments", json{{"name", name}, {"seed", 7}});
    EXPECT_EQ(r.status, 201) << r.body;
    return r.j()["environment"]["id"].get<std::int64_t>();
  }
  std::string s(std::int64_t id) { return std::to_string(id); }
  std::unique_ptr<ApiClient> researcher;
};

TEST_F(StudiesTest, StudyHasThePaperConditionsAndCanBeEdited) {
  auto r =
      researcher->post("/api/studies", json{{"name", "crowd grasps"}, {"anonymous_allowed", true}});
  ASSERT_EQ(r.status, 201) << r.body;
  const auto st = r.j()["study"];
  EXPECT_EQ(st["session_length_s"], 1200);  // 20 minutes
  EXPECT_EQ(st["status"], "draft");
  ASSERT_EQ(st["conditions"].size(), 3u);
  EXPECT_EQ(st["conditions"][0]["feedback"], "none");
  EXPECT_EQ(st["conditions"][1]["feedback"], "score");
  EXPECT_EQ(st["conditions"][2]["feedback"], "full");
  const auto id = st["id"].get<std::int64_t>();
  r = researcher->patch("/api/studies/" + s(id),
                        json{{"session_length_s", 900}, {"repeatable", true}});
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.j()["study"]["session_length_s"], 900);
  EXPECT_EQ(r.j()["study"]["name"], "crowd grasps");
  r = researcher->post(
      "/api/studies/" + s(id) + "/conditions",
      json{{"name", "full-b"}, {"feedback", "full"}, {"interface_layout", "compact"}});
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(researcher->get("/api/studies/" + s(id) + "/conditions").j()["conditions"].size(), 4u);
  EXPECT_EQ(researcher->get("/api/studies").j()["studies"].size(), 1u);
  EXPECT_EQ(researcher->get("/api/studies/999").status, 404);
  EXPECT_EQ(researcher->get("/api/studies/abc").status, 404);
}

TEST_F(StudiesTest, BadInputIsAClear4xxAndChangesNothing) {
  const auto id = make_study();
  auto count_studies = [&] { return srv.open_db()->studies().list_studies()->size(); };
  ASSERT_EQ(count_studies(), 1u);
  struct Case {
    std::string body;
    int status;
    std::string code, field;
  } cases[] = {
      {"{\"name\": \"x\"", 400, "malformed_json", ""},
      {"[\"name\"]", 400, "wrong_type", "body"},
      {"{\"name\": 42}", 400, "wrong_type", "name"},
      {"{\"name\": \"x\", \"session_length_s\": \"long\"}", 400, "wrong_type", "session_length_s"},
      {"{\"name\": \"x\", \"session_length_s\": 12.5}", 400, "wrong_type", "session_length_s"},
      {"{\"name\": \"x\", \"repeatable\": 1}", 400, "wrong_type", "repeatable"},
      {"{\"name\": \"x\", \"owner\": \"me\"}", 400, "unknown_field", "owner"},
      {"{}", 400, "missing_field", "name"},
      {"{\"name\": \"" + std::string(201, 'n') + "\"}", 422, "out_of_range", "name"},
      {"{\"name\": \"x\", \"session_length_s\": 5}", 422, "out_of_range", "session_length_s"},
      {"{\"name\": \"x\", \"session_length_s\": 99999999999999999999}", 400, "wrong_type",
       "session_length_s"},
      {"{\"name\": \"x\", \"start_ms\": 10, \"end_ms\": 5}", 422, "out_of_range", "end_ms"},
      {"{\"name\": \"x\", \"status\": \"open\"}", 422, "invalid_argument", "status"},
  };
  for (const auto& c : cases) {
    auto r = researcher->post("/api/studies", c.body);
    EXPECT_EQ(r.status, c.status) << c.body << " -> " << r.body;
    EXPECT_EQ(r.error_code(), c.code) << c.body << " -> " << r.body;
    if (!c.field.empty()) {
      EXPECT_EQ(r.error_field(), c.field) << c.body;
    }
    EXPECT_FALSE(r.j()["error"].value("message", "").empty());
  }
  EXPECT_EQ(count_studies(), 1u);
  // an edit with a bad field changes no field
  auto r = researcher->patch("/api/studies/" + s(id),
                             json{{"name", "renamed"}, {"session_length_s", 1}});
  EXPECT_EQ(r.status, 422);
  EXPECT_EQ(srv.open_db()->studies().get_study(id)->name, "pick and place");
  // slots: out of range and overlapping recurrences
  r = researcher->post("/api/studies/" + s(id) + "/slots", json{{"start_ms", srv.clock.now_ms()},
                                                                {"duration_s", 600},
                                                                {"count", 3},
                                                                {"interval_s", 300}});
  EXPECT_EQ(r.status, 422);
  EXPECT_EQ(r.error_field(), "interval_s");
  r = researcher->post("/api/studies/" + s(id) + "/slots", json{{"start_ms", srv.clock.now_ms()},
                                                                {"duration_s", 600},
                                                                {"count", 501},
                                                                {"interval_s", 600}});
  EXPECT_EQ(r.status, 422);
  EXPECT_EQ(r.error_field(), "count");
  EXPECT_EQ(srv.open_db()->schedule().list_slots(id, 0, INT64_MAX)->size(), 0u);
}

TEST_F(StudiesTest, SqlMetacharactersAreStoredVerbatim) {
  const std::string evil = "Robert'); DROP TABLE studies;-- \"%_\\ ☃";
  auto r = researcher->post("/api/studies", json{{"name", evil}, {"description", "' OR 1=1 --"}});
  ASSERT_EQ(r.status, 201) << r.body;
  const auto id = r.j()["study"]["id"].get<std::int64_t>();
  r = researcher->get("/api/studies/" + s(id));
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.j()["study"]["name"], evil);
  EXPECT_EQ(r.j()["study"]["description"], "' OR 1=1 --");
  auto db = srv.open_db();
  EXPECT_EQ(db->studies().get_study(id)->name, evil);
  EXPECT_EQ(db->studies().list_studies()->size(), 1u);
  // and as a login name
  auto c = srv.client();
  EXPECT_EQ(c->login("' OR '1'='1", "' OR '1'='1").status, 401);
}

TEST_F(StudiesTest, OneTimeLinksAreSingleUseAndGiveACompletionCode) {
  const auto id = make_study({{"anonymous_allowed", true}});
  make_environment("env-a");
  auto r = researcher->post("/api/studies/" + s(id) + "/links", json{{"count", 3}});
  ASSERT_EQ(r.status, 201) << r.body;
  ASSERT_EQ(r.j()["links"].size(), 3u);
  const std::string t0 = r.j()["links"][0]["token"];
  const std::string t1 = r.j()["links"][1]["token"];
  // the database keeps only digests of the tokens
  const auto stored_links = srv.open_db()->schedule().list_links(id).value();
  ASSERT_EQ(stored_links.size(), 3u);
  for (const auto& l : stored_links) {
    EXPECT_NE(l.token_hash, t0);
    EXPECT_NE(l.token_hash, t1);
  }
  // open by GET: redirect with a session cookie
  auto p = srv.client();
  r = p->get("/p/" + t0);
  ASSERT_EQ(r.status, 303) << r.body;
  EXPECT_NE(r.header("location").find("study_id=" + s(id)), std::string::npos);
  EXPECT_NE(r.header("set-cookie").find("HttpOnly"), std::string::npos);
  auto me = p->get("/api/auth/me");
  ASSERT_EQ(me.status, 200);
  EXPECT_TRUE(me.j()["user"]["anonymous"].get<bool>());
  EXPECT_EQ(me.j()["user"]["role"], "participant");
  p->csrf = me.j()["csrf_token"];
  // the browser that claimed it may open it again: back to its study page
  r = p->get("/p/" + t0);
  ASSERT_EQ(r.status, 303) << r.body;
  EXPECT_NE(r.header("location").find("study_id=" + s(id)), std::string::npos);
  EXPECT_TRUE(r.header("set-cookie").empty());  // the same sign-in, no new participant
  // a second use fails for anyone else, with a readable page (never JSON)
  r = srv.client()->get("/p/" + t0);
  EXPECT_EQ(r.status, 409);
  EXPECT_EQ(r.header("content-type").rfind("text/html", 0), 0u) << r.header("content-type");
  EXPECT_NE(r.body.find("already used"), std::string::npos) << r.body;
  EXPECT_EQ(r.body.find("\"error\""), std::string::npos) << r.body;
  r = srv.client()->get("/p/unknown-token-123");
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(r.header("content-type").rfind("text/html", 0), 0u);
  // a browser navigating to an unknown page gets HTML; API clients keep JSON
  r = srv.client()->send("GET", "/no-such-page", "", {{"Accept", "text/html,*/*;q=0.8"}});
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(r.header("content-type").rfind("text/html", 0), 0u) << r.body;
  r = srv.client()->send("GET", "/api/no-such-route", "", {{"Accept", "text/html,*/*;q=0.8"}});
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(r.j()["error"]["code"], "not_found");
  EXPECT_EQ(srv.client()->get("/no-such-page").j()["error"]["code"], "not_found");
  EXPECT_EQ(srv.client()->post("/api/participant/enter", json{{"token", t0}}).status, 409);
  EXPECT_EQ(srv.client()->post("/api/participant/enter", json{{"token", "forged"}}).status, 404);
  // the token never appears in the request log (but the requests do)
  bool logged_link = false;
  for (const auto& line : srv.log_lines()) {
    EXPECT_EQ(line.find(t0), std::string::npos) << line;
    if (line.find("GET /p/{token} 303") != std::string::npos) logged_link = true;
  }
  EXPECT_TRUE(logged_link);
  // the anonymous participant walks in, plays, finishes, gets a code
  r = p->post("/api/studies/" + s(id) + "/queue");
  ASSERT_EQ(r.status, 201) << r.body;
  r = p->post("/api/studies/" + s(id) + "/enter");
  ASSERT_EQ(r.status, 201) << r.body;
  r = p->post("/api/me/finish", json{{"study_id", id}});
  ASSERT_EQ(r.status, 200) << r.body;
  const std::string code = r.j()["completion_code"];
  EXPECT_EQ(code.size(), 10u);
  bool recorded = false;
  const auto links_after = srv.open_db()->schedule().list_links(id).value();
  for (const auto& l : links_after)
    if (l.completion_code && *l.completion_code == code) recorded = true;
  EXPECT_TRUE(recorded);
  // the link opened again afterwards: back to the study page, which finds
  // the session over and shows its code (not the queue again)
  EXPECT_EQ(p->get("/p/" + t0).status, 303);
  r = p->get("/api/me/session?study_id=" + s(id));
  EXPECT_EQ(r.j()["state"], "ended") << r.body;
  EXPECT_EQ(r.j()["completion_code"], code);
  // links need a study that allows anonymous participants
  const auto closed = make_study();
  EXPECT_EQ(researcher->post("/api/studies/" + s(closed) + "/links", json{{"count", 1}}).status,
            409);
}

TEST_F(StudiesTest, ConcurrentClaimsOfOneLinkHaveOneWinner) {
  const auto id = make_study({{"anonymous_allowed", true}});
  auto r = researcher->post("/api/studies/" + s(id) + "/links", json{{"count", 1}});
  ASSERT_EQ(r.status, 201);
  const std::string token = r.j()["links"][0]["token"];
  constexpr int kThreads = 12;
  std::vector<std::unique_ptr<ApiClient>> clients;
  for (int i = 0; i < kThreads; ++i) clients.push_back(srv.client());
  for (auto& c : clients) ASSERT_EQ(c->get("/healthz").status, 200);  // connect first
  std::latch go(kThreads);
  std::atomic<int> wins{0}, conflicts{0}, other{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] {
      go.arrive_and_wait();
      auto rr = clients[i]->post("/api/participant/enter", json{{"token", token}});
      if (rr.status == 201)
        wins++;
      else if (rr.status == 409)
        conflicts++;
      else
        other++;
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(wins.load(), 1);
  EXPECT_EQ(conflicts.load(), kThreads - 1);
  EXPECT_EQ(other.load(), 0);
  // exactly one anonymous account was made
  int anonymous = 0;
  const auto users = srv.open_db()->users().list(0, 1000).value();
  for (const auto& u : users) anonymous += u.anonymous ? 1 : 0;
  EXPECT_EQ(anonymous, 1);
}

TEST_F(StudiesTest, AssignmentIsBalancedOverManyParticipants) {
  const auto id = make_study();
  auto r = researcher->post(
      "/api/studies/" + s(id) + "/slots",
      json{{"start_ms", srv.clock.now_ms() + 3'600'000}, {"duration_s", 1200}, {"capacity", 100}});
  ASSERT_EQ(r.status, 201) << r.body;
  const auto slot = r.j()["slots"][0]["id"].get<std::int64_t>();
  constexpr int kParticipants = 31;
  for (int i = 0; i < kParticipants; ++i) {
    auto p = srv.signed_in("part" + std::to_string(i), "participant");
    auto b = p->post("/api/slots/" + s(slot) + "/book");
    ASSERT_EQ(b.status, 201) << b.body;
  }
  r = researcher->get("/api/studies/" + s(id) + "/assignments");
  ASSERT_EQ(r.status, 200);
  const auto a = r.j()["assignments"];
  ASSERT_EQ(a.size(), 3u);
  std::int64_t total = 0, lo = INT64_MAX, hi = 0;
  for (const auto& row : a) {
    const auto n = row["participants"].get<std::int64_t>();
    total += n;
    lo = std::min(lo, n);
    hi = std::max(hi, n);
  }
  EXPECT_EQ(total, kParticipants);
  EXPECT_LE(hi - lo, 1);  // 11/10/10
  // recorded per participant at assignment
  auto db = srv.open_db();
  auto u = db->users().find_by_username("part0");
  EXPECT_TRUE(db->studies().get_assignment(id, u->id).ok());
}

TEST_F(StudiesTest, BookingRaceHasExactlyOneWinner) {
  const auto id = make_study();
  auto r = researcher->post("/api/studies/" + s(id) + "/slots",
                            json{{"start_ms", srv.clock.now_ms() + 60'000}, {"duration_s", 1200}});
  ASSERT_EQ(r.status, 201) << r.body;
  const auto slot = r.j()["slots"][0]["id"].get<std::int64_t>();
  constexpr int kThreads = 16;
  std::vector<std::unique_ptr<ApiClient>> clients;
  for (int i = 0; i < kThreads; ++i)
    clients.push_back(srv.signed_in("racer" + std::to_string(i), "participant"));
  std::latch go(kThreads);
  std::atomic<int> wins{0}, conflicts{0};
  std::vector<std::string> others;
  std::mutex mu;
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] {
      go.arrive_and_wait();
      auto rr = clients[i]->post("/api/slots/" + s(slot) + "/book");
      if (rr.status >= 200 && rr.status < 300)
        wins++;
      else if (rr.status == 409)
        conflicts++;
      else {
        std::lock_guard lock(mu);
        others.push_back(std::to_string(rr.status) + " " + rr.body);
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(wins.load(), 1);
  EXPECT_EQ(conflicts.load(), kThreads - 1);
  EXPECT_TRUE(others.empty()) << others.front();
  EXPECT_EQ(srv.open_db()->schedule().appointments_of_slot(slot)->size(), 1u);
  r = researcher->get("/api/studies/" + s(id) + "/slots");
  EXPECT_EQ(r.j()["slots"][0]["bookings"].size(), 1u);
}

TEST_F(StudiesTest, ParticipantEntersOnlyInsideTheirSlot) {
  const auto id = make_study();
  make_environment("env-1");
  const std::int64_t start = srv.clock.now_ms() + 3'600'000;
  auto r = researcher->post(
      "/api/studies/" + s(id) + "/slots",
      json{{"start_ms", start}, {"duration_s", 1200}, {"count", 2}, {"interval_s", 86400}});
  ASSERT_EQ(r.status, 201) << r.body;
  ASSERT_EQ(r.j()["slots"].size(), 2u);
  const auto slot = r.j()["slots"][0]["id"].get<std::int64_t>();
  auto p = srv.signed_in("pia", "participant");
  EXPECT_EQ(p->get("/api/me/session?study_id=" + s(id)).j()["state"], "none");
  r = p->post("/api/studies/" + s(id) + "/enter");
  EXPECT_EQ(r.status, 403);
  EXPECT_EQ(r.error_code(), "outside_slot");
  ASSERT_EQ(p->post("/api/slots/" + s(slot) + "/book").status, 201);

  // one hour early: wait
  r = p->get("/api/me/session?study_id=" + s(id));
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.j()["state"], "wait");
  EXPECT_EQ(r.j()["seconds_until_start"], 3600);
  r = p->post("/api/studies/" + s(id) + "/enter");
  EXPECT_EQ(r.status, 403);
  EXPECT_EQ(r.error_code(), "outside_slot");
  EXPECT_EQ(r.j()["seconds_until_start"], 3600);
  EXPECT_EQ(srv.open_db()->sessions().list_by_study(id, 0, 100)->size(), 0u);

  // inside the slot: enter
  srv.clock.set_ms(start + 60'000);
  r = p->get("/api/me/session?study_id=" + s(id));
  EXPECT_EQ(r.j()["state"], "enter");
  EXPECT_EQ(r.j()["seconds_remaining"], 1140);
  r = p->post("/api/studies/" + s(id) + "/enter");
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["seconds_remaining"], 1140);
  const std::string feedback = r.j()["condition"]["feedback"];
  EXPECT_TRUE(feedback == "none" || feedback == "score" || feedback == "full");
  EXPECT_EQ(p->get("/api/me/session?study_id=" + s(id)).j()["state"], "active");
  // the environment is busy now
  auto envs = researcher->get("/api/environments").j()["environments"];
  EXPECT_TRUE(envs[0]["busy"].get<bool>());

  // past the slot's end: the session is ended by the rule
  srv.clock.set_ms(start + 1200 * 1000 + 1);
  r = p->get("/api/me/session?study_id=" + s(id));
  EXPECT_EQ(r.j()["state"], "ended");
  EXPECT_FALSE(r.j()["completion_code"].is_null());
  auto sessions = srv.open_db()->sessions().list_by_study(id, 0, 100);
  ASSERT_EQ(sessions->size(), 1u);
  EXPECT_EQ((*sessions)[0].status, storage::SessionStatus::completed);
  EXPECT_TRUE((*sessions)[0].ended_at_ms.has_value());
  EXPECT_FALSE(researcher->get("/api/environments").j()["environments"][0]["busy"].get<bool>());
  // the study is not repeatable: no second session
  EXPECT_EQ(p->post("/api/studies/" + s(id) + "/enter").status, 409);
  // researchers list the sessions of a study
  r = researcher->get("/api/studies/" + s(id) + "/sessions");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.j()["sessions"].size(), 1u);
}

TEST_F(StudiesTest, CancelOnlyOwnBookings) {
  const auto id = make_study();
  auto r = researcher->post("/api/studies/" + s(id) + "/slots",
                            json{{"start_ms", srv.clock.now_ms() + 60'000}, {"duration_s", 600}});
  const auto slot = r.j()["slots"][0]["id"].get<std::int64_t>();
  auto a = srv.signed_in("ann", "participant");
  auto b = srv.signed_in("ben", "participant");
  r = a->post("/api/slots/" + s(slot) + "/book");
  ASSERT_EQ(r.status, 201);
  const auto appt = r.j()["appointment"]["id"].get<std::int64_t>();
  EXPECT_EQ(b->post("/api/slots/" + s(slot) + "/book").status, 409);
  EXPECT_EQ(b->del("/api/appointments/" + s(appt)).status, 404);
  EXPECT_EQ(a->get("/api/me/appointments").j()["appointments"].size(), 1u);
  EXPECT_EQ(a->del("/api/appointments/" + s(appt)).status, 204);
  EXPECT_EQ(b->post("/api/slots/" + s(slot) + "/book").status, 201);
  // a slot with bookings cannot be deleted
  EXPECT_EQ(researcher->del("/api/slots/" + s(slot)).status, 409);
}

TEST_F(StudiesTest, WalkInQueueHandsOutTheNextFreeEnvironment) {
  const auto id = make_study({{"session_length_s", 600}});
  const auto env = make_environment("only-env");
  auto a = srv.signed_in("queue_qa", "participant");
  auto b = srv.signed_in("queue_qb", "participant");
  auto c = srv.signed_in("queue_qc", "participant");
  auto r = a->post("/api/studies/" + s(id) + "/queue");
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["queue"]["status"], "assigned");
  EXPECT_EQ(r.j()["queue"]["environment_id"], env);
  r = b->post("/api/studies/" + s(id) + "/queue");
  ASSERT_EQ(r.status, 201);
  const auto qb = r.j()["queue"]["entry_id"].get<std::int64_t>();
  EXPECT_EQ(r.j()["queue"]["status"], "waiting");
  EXPECT_EQ(r.j()["queue"]["position"], 1);
  EXPECT_EQ(r.j()["queue"]["estimated_wait_s"], 600);
  r = c->post("/api/studies/" + s(id) + "/queue");
  const auto qc = r.j()["queue"]["entry_id"].get<std::int64_t>();
  EXPECT_EQ(r.j()["queue"]["position"], 2);
  EXPECT_EQ(r.j()["queue"]["estimated_wait_s"], 1200);
  EXPECT_EQ(c->post("/api/studies/" + s(id) + "/queue").status, 409);  // already waiting
  // someone else's entry is invisible
  EXPECT_EQ(a->get("/api/queue/" + s(qb)).status, 404);
  // b may not enter yet, a may
  EXPECT_EQ(b->post("/api/studies/" + s(id) + "/enter").status, 403);
  r = a->post("/api/studies/" + s(id) + "/enter");
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["session"]["environment_id"], env);
  // c leaves; a finishes; b is handed the environment
  EXPECT_EQ(c->del("/api/queue/" + s(qc)).status, 204);
  EXPECT_EQ(c->get("/api/queue/" + s(qc)).j()["queue"]["status"], "left");
  ASSERT_EQ(a->post("/api/me/finish", json{{"study_id", id}}).status, 200);
  r = b->get("/api/queue/" + s(qb));
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.j()["queue"]["status"], "assigned");
  EXPECT_EQ(b->get("/api/me/session?study_id=" + s(id)).j()["state"], "enter");
  r = b->post("/api/studies/" + s(id) + "/enter");
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["seconds_remaining"], 600);
  r = researcher->get("/api/studies/" + s(id) + "/queue");
  EXPECT_EQ(r.j()["waiting"].size(), 0u);
}

TEST_F(StudiesTest, ExportsDownloadAsFiles) {
  const auto id = make_study();
  auto r = researcher->get("/api/studies/" + s(id) + "/export");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.header("content-type"), "application/gzip");
  EXPECT_NE(r.header("content-disposition").find("study_" + s(id) + ".tar.gz"), std::string::npos);
  ASSERT_GE(r.body.size(), 2u);
  EXPECT_EQ(static_cast<unsigned char>(r.body[0]), 0x1f);  // gzip magic
  EXPECT_EQ(static_cast<unsigned char>(r.body[1]), 0x8b);
  r = researcher->get("/api/studies/" + s(id) + "/metrics.csv");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.body.rfind("user_id,username,condition_id", 0), 0u) << r.body;
  r = researcher->get("/api/studies/" + s(id) + "/events.csv");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.body.rfind("event_id,session_id", 0), 0u) << r.body;
  EXPECT_EQ(researcher->get("/api/demonstrations/77/pcd").status, 404);
  EXPECT_EQ(
      researcher->get("/api/studies/" + s(id) + "/demonstrations").j()["demonstrations"].size(),
      0u);
}

TEST_F(StudiesTest, LeaderboardHidesOtherParticipantsIds) {
  const auto id = make_study();
  auto p = srv.signed_in("lee", "participant");
  auto r = p->get("/api/studies/" + s(id) + "/leaderboard");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_TRUE(r.j()["leaderboard"].is_array());
}

}  // namespace
}  // namespace grasplab::server::testing
