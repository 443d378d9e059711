// Crowd platforms over HTTP: per-study platform settings and their
// validation, the study's open link, platform ids read from links, the
// repeat rules for a returning platform id, the MTurk preview, the consent
// step, the completion redirect and the browser check's throughput probe.
// A real server on 127.0.0.1 and a real SQLite file (test_server.hpp).
#include "test_server.hpp"

namespace grasplab::server::testing {
namespace {

constexpr const char* kProlificRedirect =
    "https://app.prolific.com/submissions/complete?cc={code}&p={pid}";

class CrowdTest : public ServerTest {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    researcher = srv.signed_in("rita", "researcher");
    auto r = researcher->post("/api/environments", json{{"name", "env-a"}, {"seed", 7}});
    EXPECT_EQ(r.status, 201) << r.body;
  }
  // An active crowd study with an open link; returns (id, open path).
  std::pair<std::int64_t, std::string> crowd_study(const std::string& platform,
                                                   const std::string& rule,
                                                   const std::string& consent = "") {
    auto r = researcher->post("/api/studies", json{{"name", "crowd " + platform},
                                                   {"status", "active"},
                                                   {"anonymous_allowed", true},
                                                   {"platform", platform},
                                                   {"repeat_rule", rule},
                                                   {"completion_redirect", kProlificRedirect},
                                                   {"consent_text", consent}});
    EXPECT_EQ(r.status, 201) << r.body;
    const auto id = r.j()["study"]["id"].get<std::int64_t>();
    r = researcher->post("/api/studies/" + std::to_string(id) + "/open-link");
    EXPECT_EQ(r.status, 201) << r.body;
    return {id, r.j().value("open_path", "")};
  }
  std::int64_t user_of(ApiClient& c) {
    auto me = c.get("/api/auth/me");
    EXPECT_EQ(me.status, 200) << me.body;
    c.csrf = me.j().value("csrf_token", "");
    return me.j()["user"]["id"].get<std::int64_t>();
  }
  json participants(std::int64_t id) {
    return researcher->get("/api/studies/" + std::to_string(id) + "/participants")
        .j()["participants"];
  }
  static bool is_html(const Reply& r) {
    return r.header("content-type").rfind("text/html", 0) == 0;
  }
  std::unique_ptr<ApiClient> researcher;
};

TEST_F(CrowdTest, PlatformSettingsAreValidatedAndTheOpenLinkNeedsAPlatform) {
  auto r = researcher->post("/api/studies", json{{"name", "plain"}, {"anonymous_allowed", true}});
  ASSERT_EQ(r.status, 201);
  const std::string id = std::to_string(r.j()["study"]["id"].get<std::int64_t>());
  EXPECT_EQ(r.j()["study"]["platform"], "none");
  EXPECT_EQ(r.j()["study"]["repeat_rule"], "resume");
  EXPECT_TRUE(r.j()["study"]["open_path"].is_null());
  struct Case {
    json body;
    std::string field;
  } cases[] = {
      {{{"platform", "amazon"}}, "platform"},
      {{{"repeat_rule", "twice"}}, "repeat_rule"},
      {{{"completion_redirect", "javascript:alert(1)"}}, "completion_redirect"},
      {{{"completion_redirect", "https://example.org/a b?cc={code}"}}, "completion_redirect"},
      {{{"completion_redirect", "https://example.org/\"><script>"}}, "completion_redirect"},
      {{{"completion_redirect", "https://example.org/" + std::string(3000, 'x')}},
       "completion_redirect"},
      {{{"consent_text", std::string(20'001, 'c')}}, "consent_text"},
      {{{"platform", 3}}, "platform"},
  };
  for (const auto& c : cases) {
    r = researcher->patch("/api/studies/" + id, c.body);
    EXPECT_GE(r.status, 400) << c.body.dump();
    EXPECT_LT(r.status, 500) << c.body.dump();
    EXPECT_EQ(r.j()["error"]["field"], c.field) << c.body.dump() << " " << r.body;
  }
  // nothing of it was stored
  auto st = researcher->get("/api/studies/" + id).j()["study"];
  EXPECT_EQ(st["platform"], "none");
  EXPECT_EQ(st["completion_redirect"], "");
  // the open link reads the platform's ids: a platform first
  r = researcher->post("/api/studies/" + id + "/open-link");
  EXPECT_EQ(r.status, 409);
  EXPECT_EQ(r.j()["error"]["field"], "platform");
  r = researcher->patch("/api/studies/" + id, json{{"platform", "prolific"},
                                                   {"completion_redirect", kProlificRedirect},
                                                   {"repeat_rule", "refuse"},
                                                   {"consent_text", "I agree."}});
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.j()["study"]["platform"], "prolific");
  EXPECT_EQ(r.j()["study"]["repeat_rule"], "refuse");
  EXPECT_EQ(r.j()["study"]["completion_redirect"], kProlificRedirect);
  r = researcher->post("/api/studies/" + id + "/open-link");
  ASSERT_EQ(r.status, 201) << r.body;
  const std::string path = r.j()["open_path"];
  EXPECT_EQ(path.rfind("/s/", 0), 0u);
  EXPECT_EQ(researcher->get("/api/studies/" + id).j()["study"]["open_path"], path);
  // replaced: the old link stops working
  r = researcher->post("/api/studies/" + id + "/open-link");
  ASSERT_EQ(r.status, 201);
  EXPECT_NE(r.j()["open_path"], path);
  EXPECT_EQ(srv.client()->get(path + "?PROLIFIC_PID=abc").status, 404);
  EXPECT_EQ(researcher->del("/api/studies/" + id + "/open-link").status, 204);
  EXPECT_TRUE(researcher->get("/api/studies/" + id).j()["study"]["open_path"].is_null());
  // a study without anonymous participants has no open link
  r = researcher->post("/api/studies", json{{"name", "closed"}, {"platform", "prolific"}});
  const std::string closed = std::to_string(r.j()["study"]["id"].get<std::int64_t>());
  EXPECT_EQ(researcher->post("/api/studies/" + closed + "/open-link").status, 409);
}

TEST_F(CrowdTest, OpenLinkStoresTheProlificIdsAndAReturningIdResumesItsSession) {
  auto [id, path] = crowd_study("prolific", "resume");
  const std::string sid = std::to_string(id);
  // bad and missing ids: readable pages, no participant
  auto r = srv.client()->get(path + "?PROLIFIC_PID=a%20b");
  EXPECT_EQ(r.status, 400);
  EXPECT_TRUE(is_html(r));
  EXPECT_NE(r.body.find("PROLIFIC_PID"), std::string::npos) << r.body;
  r = srv.client()->get(path + "?PROLIFIC_PID=" + std::string(200, 'a'));
  EXPECT_EQ(r.status, 400);
  r = srv.client()->get(path + "?STUDY_ID=s1");
  EXPECT_EQ(r.status, 400);
  EXPECT_NE(r.body.find("ID is missing"), std::string::npos) << r.body;
  EXPECT_TRUE(participants(id).empty());

  auto a = srv.client();
  r = a->get(path + "?PROLIFIC_PID=5f0c1a&STUDY_ID=st-1&SESSION_ID=se-1");
  ASSERT_EQ(r.status, 303) << r.body;
  EXPECT_NE(r.header("location").find("study_id=" + sid), std::string::npos);
  const auto ua = user_of(*a);
  auto ps = participants(id);
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0]["user_id"], ua);
  EXPECT_EQ(ps[0]["platform"], "prolific");
  EXPECT_EQ(ps[0]["platform_pid"], "5f0c1a");
  EXPECT_EQ(ps[0]["platform_study_id"], "st-1");
  EXPECT_EQ(ps[0]["platform_session_id"], "se-1");
  ASSERT_EQ(a->post("/api/studies/" + sid + "/queue").status, 201);
  r = a->post("/api/studies/" + sid + "/enter");
  ASSERT_EQ(r.status, 201) << r.body;
  const auto session = r.j()["session"]["id"];

  // the same Prolific id from another browser gets that session back
  auto b = srv.client();
  r = b->get(path + "?PROLIFIC_PID=5f0c1a&STUDY_ID=st-1&SESSION_ID=se-2");
  ASSERT_EQ(r.status, 303) << r.body;
  EXPECT_EQ(user_of(*b), ua);
  r = b->get("/api/me/session?study_id=" + sid);
  EXPECT_EQ(r.j()["state"], "active") << r.body;
  EXPECT_EQ(r.j()["session"]["id"], session);
  EXPECT_EQ(participants(id).size(), 1u);  // no second participant
  // the researcher sees the platform id with the session
  auto sessions = researcher->get("/api/studies/" + sid + "/sessions").j()["sessions"];
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0]["platform_pid"], "5f0c1a");

  // finishing gives the completion redirect with the code and id filled in
  r = b->post("/api/me/finish", json{{"study_id", id}});
  ASSERT_EQ(r.status, 200) << r.body;
  const std::string code = r.j()["completion_code"];
  EXPECT_EQ(r.j()["completion_redirect"],
            "https://app.prolific.com/submissions/complete?cc=" + code + "&p=5f0c1a");
  r = a->get("/api/me/session?study_id=" + sid);
  EXPECT_EQ(r.j()["state"], "ended");
  EXPECT_EQ(r.j()["completion_redirect"],
            "https://app.prolific.com/submissions/complete?cc=" + code + "&p=5f0c1a");
  // and coming back after the end: the end page again, never a second session
  auto c = srv.client();
  ASSERT_EQ(c->get(path + "?PROLIFIC_PID=5f0c1a").status, 303);
  EXPECT_EQ(user_of(*c), ua);
  EXPECT_EQ(c->get("/api/me/session?study_id=" + sid).j()["state"], "ended");
  EXPECT_EQ(c->post("/api/studies/" + sid + "/queue").status, 409);
}

TEST_F(CrowdTest, RefuseRuleRefusesAnotherBrowserButNotTheOwner) {
  auto [id, path] = crowd_study("generic", "refuse");
  auto a = srv.client();
  ASSERT_EQ(a->get(path + "?pid=worker-7").status, 303);
  const auto ua = user_of(*a);
  auto r = srv.client()->get(path + "?pid=worker-7");
  EXPECT_EQ(r.status, 409);
  EXPECT_TRUE(is_html(r));
  EXPECT_NE(r.body.find("already taken part"), std::string::npos) << r.body;
  EXPECT_EQ(r.body.find("\"error\""), std::string::npos);
  // the browser that owns it goes back to its page, no new sign-in
  r = a->get(path + "?pid=worker-7");
  EXPECT_EQ(r.status, 303);
  EXPECT_TRUE(r.header("set-cookie").empty());
  EXPECT_EQ(user_of(*a), ua);
  EXPECT_EQ(participants(id).size(), 1u);
  // another id is a new participant
  ASSERT_EQ(srv.client()->get(path + "?pid=worker-8").status, 303);
  EXPECT_EQ(participants(id).size(), 2u);
}

TEST_F(CrowdTest, AllowRuleStartsANewParticipationOnlyAfterTheLastEnded) {
  auto [id, path] = crowd_study("prolific", "allow");
  const std::string sid = std::to_string(id);
  auto a = srv.client();
  ASSERT_EQ(a->get(path + "?PROLIFIC_PID=p1").status, 303);
  const auto ua = user_of(*a);
  ASSERT_EQ(a->post("/api/studies/" + sid + "/queue").status, 201);
  ASSERT_EQ(a->post("/api/studies/" + sid + "/enter").status, 201);
  // while it runs, the id comes back to it (never two sessions at once)
  auto b = srv.client();
  ASSERT_EQ(b->get(path + "?PROLIFIC_PID=p1").status, 303);
  EXPECT_EQ(user_of(*b), ua);
  ASSERT_EQ(a->post("/api/me/finish", json{{"study_id", id}}).status, 200);
  // after it ended: a new participation, attempt 2
  auto c = srv.client();
  ASSERT_EQ(c->get(path + "?PROLIFIC_PID=p1").status, 303);
  EXPECT_NE(user_of(*c), ua);
  auto ps = participants(id);
  ASSERT_EQ(ps.size(), 2u);
  EXPECT_EQ(ps[1]["attempt"], 2);
  EXPECT_EQ(ps[1]["platform_pid"], "p1");
  EXPECT_EQ(c->post("/api/studies/" + sid + "/queue").status, 201);
}

TEST_F(CrowdTest, MturkPreviewShowsAPageAndOneTimeLinksKeepTheirUse) {
  auto [id, path] = crowd_study("mturk", "resume");
  const std::string sid = std::to_string(id);
  auto r = srv.client()->get(path + "?assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE&hitId=H1");
  EXPECT_EQ(r.status, 200);
  EXPECT_TRUE(is_html(r));
  EXPECT_NE(r.body.find("Preview"), std::string::npos) << r.body;
  EXPECT_TRUE(r.header("set-cookie").empty());
  EXPECT_TRUE(participants(id).empty());

  r = researcher->post("/api/studies/" + sid + "/links", json{{"count", 2}});
  ASSERT_EQ(r.status, 201);
  const std::string t0 = r.j()["links"][0]["token"], t1 = r.j()["links"][1]["token"];
  // a preview through a one-time link does not use it up
  r = srv.client()->get("/p/" + t0 + "?assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE&hitId=H1");
  EXPECT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("Preview"), std::string::npos);
  auto a = srv.client();
  r = a->get("/p/" + t0 + "?workerId=A1B2C3&assignmentId=AS1&hitId=H1");
  ASSERT_EQ(r.status, 303) << r.body;
  const auto ua = user_of(*a);
  auto ps = participants(id);
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0]["platform"], "mturk");
  EXPECT_EQ(ps[0]["platform_pid"], "A1B2C3");
  EXPECT_EQ(ps[0]["platform_study_id"], "H1");
  EXPECT_EQ(ps[0]["platform_session_id"], "AS1");
  // the same worker on a second link: their own participation, and the
  // second link stays unused for someone else
  auto b = srv.client();
  ASSERT_EQ(b->get("/p/" + t1 + "?workerId=A1B2C3&assignmentId=AS2&hitId=H1").status, 303);
  EXPECT_EQ(user_of(*b), ua);
  auto links = researcher->get("/api/studies/" + sid + "/links").j()["links"];
  int used = 0;
  for (const auto& l : links) used += l["used_at_ms"].is_null() ? 0 : 1;
  EXPECT_EQ(used, 1);
  // a damaged id on a link: a readable page, the link still unused
  r = srv.client()->get("/p/" + t1 + "?workerId=%3Cscript%3E");
  EXPECT_EQ(r.status, 400);
  EXPECT_TRUE(is_html(r));
  EXPECT_NE(r.body.find("workerId"), std::string::npos);
  ASSERT_EQ(srv.client()->get("/p/" + t1 + "?workerId=W2&assignmentId=AS3&hitId=H1").status, 303);
  EXPECT_EQ(participants(id).size(), 2u);
}

TEST_F(CrowdTest, ConsentIsAskedBeforeTheSessionAndADeclineIsRecorded) {
  auto [id, path] = crowd_study("generic", "resume", "I agree to be recorded.");
  const std::string sid = std::to_string(id);
  auto a = srv.client();
  ASSERT_EQ(a->get(path + "?pid=c1").status, 303);
  user_of(*a);
  auto r = a->get("/api/me/session?study_id=" + sid);
  EXPECT_EQ(r.j()["consent"]["state"], "pending") << r.body;
  EXPECT_EQ(r.j()["consent"]["text"], "I agree to be recorded.");
  r = a->post("/api/studies/" + sid + "/queue");
  EXPECT_EQ(r.status, 403);
  EXPECT_EQ(r.j()["error"]["code"], "consent_required");
  EXPECT_EQ(a->post("/api/me/consent", json{{"study_id", id}}).status, 400);  // accept missing
  EXPECT_EQ(a->post("/api/me/consent", json{{"study_id", id}, {"accept", "yes"}}).status, 400);
  r = a->post("/api/me/consent", json{{"study_id", id}, {"accept", false}});
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.j()["consent"], "declined");
  EXPECT_EQ(a->post("/api/studies/" + sid + "/queue").j()["error"]["code"], "consent_declined");
  EXPECT_EQ(a->post("/api/studies/" + sid + "/enter").j()["error"]["code"], "consent_declined");
  EXPECT_EQ(a->post("/api/me/consent", json{{"study_id", id}, {"accept", true}}).status, 409);
  EXPECT_EQ(a->get("/api/me/session?study_id=" + sid).j()["consent"]["state"], "declined");
  auto ps = participants(id);
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0]["consent"], "declined");
  EXPECT_FALSE(ps[0]["consent_at_ms"].is_null());

  auto b = srv.client();
  ASSERT_EQ(b->get(path + "?pid=c2").status, 303);
  user_of(*b);
  ASSERT_EQ(b->post("/api/me/consent", json{{"study_id", id}, {"accept", true}}).status, 200);
  EXPECT_EQ(b->post("/api/me/consent", json{{"study_id", id}, {"accept", true}}).status, 200);
  EXPECT_EQ(b->post("/api/studies/" + sid + "/queue").status, 201);
  EXPECT_EQ(b->post("/api/studies/" + sid + "/enter").status, 201);
}

TEST_F(CrowdTest, ThroughputProbeIsBoundedAndNeedsASignIn) {
  auto p = srv.signed_in("pat", "participant");
  auto r = p->get("/api/probe?bytes=1000");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.body.size(), 1000u);
  EXPECT_EQ(r.header("cache-control"), "no-store");
  EXPECT_EQ(p->get("/api/probe").body.size(), 256u * 1024u);
  EXPECT_EQ(p->get("/api/probe?bytes=0").status / 100, 4);
  EXPECT_EQ(p->get("/api/probe?bytes=2000000").status / 100, 4);
  EXPECT_EQ(p->get("/api/probe?bytes=lots").status / 100, 4);
  EXPECT_EQ(srv.client()->get("/api/probe?bytes=10").status, 401);
}

}  // namespace
}  // namespace grasplab::server::testing
