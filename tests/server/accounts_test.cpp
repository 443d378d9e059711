// Accounts over HTTP: the whole life cycle, what is stored (hashes only),
// cookies, CSRF and Origin checks, login rate limiting, admin tasks.
#include <thread>

#include "grasplab/server/security.hpp"
#include "test_server.hpp"

namespace grasplab::server::testing {
namespace {

TEST_F(ServerTest, AccountLifeCycle) {
  auto c = srv.client();
  // register
  auto r = c->post(
      "/api/auth/register",
      json{{"username", "paula"}, {"email", "paula@example.org"}, {"password", "first password"}});
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["user"]["role"], "participant");
  EXPECT_FALSE(r.j()["user"].contains("password_hash"));
  // the same name again is a conflict; a short password is out of range
  EXPECT_EQ(c->post("/api/auth/register", json{{"username", "PAULA"}, {"password", "another one"}})
                .status,
            409);
  r = c->post("/api/auth/register", json{{"username", "short"}, {"password", "1234567"}});
  EXPECT_EQ(r.status, 422);
  EXPECT_EQ(r.error_field(), "password");

  // not signed in yet
  EXPECT_EQ(c->get("/api/auth/me").status, 401);
  EXPECT_EQ(c->login("paula", "wrong password").status, 401);
  r = c->login("paula", "first password");
  ASSERT_EQ(r.status, 200) << r.body;
  const std::string cookie = r.header("set-cookie");
  EXPECT_NE(cookie.find("grasplab_session="), std::string::npos);
  EXPECT_NE(cookie.find("HttpOnly"), std::string::npos);
  EXPECT_NE(cookie.find("SameSite=Strict"), std::string::npos);
  EXPECT_EQ(cookie.find("Secure"), std::string::npos);  // plain HTTP
  ASSERT_FALSE(c->csrf.empty());
  r = c->get("/api/auth/me");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.j()["user"]["username"], "paula");
  EXPECT_EQ(r.j()["csrf_token"], c->csrf);
  // login by email works too
  auto by_mail = srv.client();
  EXPECT_EQ(by_mail->login("paula@example.org", "first password").status, 200);

  // only digests are stored: no password, no session token in the database
  const std::string token = c->http.cookies().at("grasplab_session");
  {
    auto db = srv.open_db();
    auto u = db->users().find_by_username("paula");
    ASSERT_TRUE(u.ok());
    ASSERT_TRUE(u->password_hash.has_value());
    EXPECT_EQ(u->password_hash->rfind("$argon2id$", 0), 0u);
    EXPECT_EQ(u->password_hash->find("first password"), std::string::npos);
    EXPECT_TRUE(db->auth().find_session(token_digest(token), srv.clock.now_ms()).ok());
    EXPECT_FALSE(db->auth().find_session(token, srv.clock.now_ms()).ok());
  }

  // change the password: the other session ends, this one is renewed
  r = c->post("/api/auth/password",
              json{{"current_password", "nope nope"}, {"new_password", "second password"}});
  EXPECT_EQ(r.status, 403);
  r = c->post("/api/auth/password",
              json{{"current_password", "first password"}, {"new_password", "second password"}});
  ASSERT_EQ(r.status, 200) << r.body;
  c->csrf = r.j()["csrf_token"];
  EXPECT_EQ(c->get("/api/auth/me").status, 200);
  EXPECT_EQ(by_mail->get("/api/auth/me").status, 401);
  EXPECT_EQ(srv.client()->login("paula", "first password").status, 401);

  // logout: the cookie is cleared and the session is gone server-side
  r = c->post("/api/auth/logout");
  ASSERT_EQ(r.status, 200);
  EXPECT_NE(r.header("set-cookie").find("Max-Age=0"), std::string::npos);
  EXPECT_EQ(c->get("/api/auth/me").status, 401);
  ApiClient replay(srv.port);
  replay.http.cookies()["grasplab_session"] = token;
  EXPECT_EQ(replay.get("/api/auth/me").status, 401);

  // reset by token: the token is written to the server log (no mail server)
  r = c->post("/api/auth/reset-request", json{{"username", "paula"}});
  EXPECT_EQ(r.status, 202);
  // an unknown account gets the same answer
  EXPECT_EQ(c->post("/api/auth/reset-request", json{{"username", "nobody"}}).status, 202);
  std::string reset_token;
  for (const auto& line : srv.log_lines()) {
    const auto p = line.find("token ");
    if (line.find("password reset") != std::string::npos && p != std::string::npos)
      reset_token = line.substr(p + 6, 43);
  }
  ASSERT_EQ(reset_token.size(), 43u);
  r = c->post("/api/auth/reset", json{{"token", reset_token}, {"new_password", "third password"}});
  ASSERT_EQ(r.status, 200) << r.body;
  // single use
  r = c->post("/api/auth/reset", json{{"token", reset_token}, {"new_password", "fourth password"}});
  EXPECT_EQ(r.status, 409);
  EXPECT_EQ(
      c->post("/api/auth/reset", json{{"token", "made-up"}, {"new_password", "fourth password"}})
          .status,
      404);
  EXPECT_EQ(c->login("paula", "second password").status, 401);
  EXPECT_EQ(c->login("paula", "third password").status, 200);
}

TEST_F(ServerTest, ResetTokensExpire) {
  srv.make_user("eve", "participant");
  auto admin = srv.signed_in("adam", "admin");
  auto db = srv.open_db();
  const auto eve = db->users().find_by_username("eve")->id;
  auto r = admin->post("/api/admin/users/" + std::to_string(eve) + "/reset-token");
  ASSERT_EQ(r.status, 201) << r.body;
  const std::string token = r.j()["token"];
  srv.clock.advance_ms(3601 * 1000);
  r = srv.client()->post("/api/auth/reset",
                         json{{"token", token}, {"new_password", "new password!"}});
  EXPECT_EQ(r.status, 404);
}

TEST_F(ServerTest, SessionsExpire) {
  auto c = srv.signed_in("sam", "participant");
  EXPECT_EQ(c->get("/api/auth/me").status, 200);
  srv.clock.advance_ms(12LL * 3600 * 1000 + 1000);
  EXPECT_EQ(c->get("/api/auth/me").status, 401);
}

TEST_F(ServerTest, CsrfTokenAndOriginAreRequiredOnStateChanges) {
  auto c = srv.signed_in("rita", "researcher");
  const json study = {{"name", "csrf study"}};
  // missing token
  auto r = c->send("POST", "/api/studies", study.dump(), {}, /*with_csrf=*/false);
  EXPECT_EQ(r.status, 403);
  EXPECT_EQ(r.error_code(), "csrf");
  // wrong token
  r = c->send("POST", "/api/studies", study.dump(), {{"X-CSRF-Token", "forged"}}, false);
  EXPECT_EQ(r.status, 403);
  EXPECT_EQ(r.error_code(), "csrf");
  // another session's token
  auto other = srv.signed_in("rob", "researcher");
  r = c->send("POST", "/api/studies", study.dump(), {{"X-CSRF-Token", other->csrf}}, false);
  EXPECT_EQ(r.error_code(), "csrf");
  // right token, foreign Origin
  r = c->send("POST", "/api/studies", study.dump(), {{"Origin", "https://evil.example"}});
  EXPECT_EQ(r.status, 403);
  EXPECT_EQ(r.error_code(), "bad_origin");
  // a foreign Origin is refused on public state changes too (login CSRF)
  r = srv.client()->send("POST", "/api/auth/login",
                         json{{"username", "rita"}, {"password", "correct horse battery"}}.dump(),
                         {{"Origin", "https://evil.example"}});
  EXPECT_EQ(r.error_code(), "bad_origin");
  // a form post (not JSON) is refused
  r = c->send("POST", "/api/studies", "name=x",
              {{"Content-Type", "application/x-www-form-urlencoded"}});
  EXPECT_EQ(r.status, 415);
  EXPECT_EQ(srv.open_db()->studies().list_studies()->size(), 0u);
  // same-origin with the token: accepted
  r = c->send("POST", "/api/studies", study.dump(),
              {{"Origin", "http://127.0.0.1:" + std::to_string(srv.port)}});
  EXPECT_EQ(r.status, 201) << r.body;
  // reads need no token
  EXPECT_EQ(c->send("GET", "/api/studies", "", {}, false).status, 200);
  EXPECT_EQ(srv.open_db()->studies().list_studies()->size(), 1u);
}

TEST_F(ServerTest, LoginRateLimitPerAccount) {
  srv.make_user("lara", "participant");
  auto c = srv.client();
  for (int i = 0; i < 5; ++i) EXPECT_EQ(c->login("lara", "bad password").status, 401);
  // over the limit: even the right password waits
  auto r = c->login("lara", "correct horse battery");
  EXPECT_EQ(r.status, 429);
  EXPECT_EQ(r.error_code(), "rate_limited");
  const int retry = std::stoi(r.header("retry-after"));
  EXPECT_GT(retry, 0);
  EXPECT_LE(retry, 15 * 60);
  // other accounts are not locked
  srv.make_user("lena", "participant");
  EXPECT_EQ(c->login("lena", "correct horse battery").status, 200);
  // after the window the account may sign in again
  srv.clock.advance_ms(static_cast<std::int64_t>(retry) * 1000 + 1);
  EXPECT_EQ(c->login("lara", "correct horse battery").status, 200);
}

TEST(LoginRateLimit, PerClientAddress) {
  TestServer srv;
  auto cfg = srv.default_config();
  cfg.login_per_ip = RateLimit{8, 60'000};
  srv.start(cfg);
  srv.make_user("ivan", "participant");
  auto c = srv.client();
  for (int i = 0; i < 8; ++i)
    EXPECT_EQ(c->login("guess" + std::to_string(i), "whatever pw").status, 401);
  auto r = c->login("ivan", "correct horse battery");
  EXPECT_EQ(r.status, 429);
  EXPECT_FALSE(r.header("retry-after").empty());
  srv.clock.advance_ms(60'001);
  EXPECT_EQ(c->login("ivan", "correct horse battery").status, 200);
}

TEST_F(ServerTest, AdminManagesAccounts) {
  auto admin = srv.signed_in("adam", "admin");
  auto r = admin->post("/api/admin/users", json{{"username", "rhea"},
                                                {"email", "rhea@lab.org"},
                                                {"password", "researcher pw"},
                                                {"role", "researcher"}});
  ASSERT_EQ(r.status, 201) << r.body;
  const auto id = r.j()["user"]["id"].get<std::int64_t>();
  r = admin->post("/api/admin/users",
                  json{{"username", "xavier"}, {"password", "password1"}, {"role", "king"}});
  EXPECT_EQ(r.status, 422);
  EXPECT_EQ(r.error_field(), "role");
  auto rhea = srv.client();
  ASSERT_EQ(rhea->login("rhea", "researcher pw").status, 200);
  EXPECT_EQ(rhea->get("/api/studies").status, 200);
  // disabling signs the account out everywhere
  r = admin->patch("/api/admin/users/" + std::to_string(id), json{{"disabled", true}});
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(rhea->get("/api/studies").status, 401);
  EXPECT_EQ(srv.client()->login("rhea", "researcher pw").status, 401);
  // an admin cannot lock themselves out
  const auto self = admin->get("/api/auth/me").j()["user"]["id"].get<std::int64_t>();
  EXPECT_EQ(admin->patch("/api/admin/users/" + std::to_string(self), json{{"role", "participant"}})
                .status,
            409);
  r = admin->get("/api/admin/users");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.j()["users"].size(), 2u);
  EXPECT_EQ(r.body.find("argon2"), std::string::npos);
}

TEST(AdminCli, CreateUserRequiresAValidPassword) {
  TestServer srv;
  auto id =
      create_user_in_db(srv.db_path, "root", "root@lab.org", "admin", "short", KdfStrength::min);
  ASSERT_FALSE(id.ok());
  EXPECT_EQ(id.error().field, "password");
  id = create_user_in_db(srv.db_path, "root", "root@lab.org", "admin", "long enough pw",
                         KdfStrength::min);
  ASSERT_TRUE(id.ok()) << id.error().to_string();
  auto dup = create_user_in_db(srv.db_path, "root", "other@lab.org", "admin", "long enough pw",
                               KdfStrength::min);
  ASSERT_FALSE(dup.ok());
  EXPECT_EQ(dup.error().code, "conflict");
}

}  // namespace
}  // namespace grasplab::server::testing

namespace grasplab::server::testing {
namespace {

TEST_F(ServerTest, WebSocketUpgradeIsAuthenticatedAndOriginChecked) {
  auto c = srv.signed_in("wendy", "participant");
  const std::string token = c->http.cookies().at("grasplab_session");
  HttpRequest req;
  req.method = "GET";
  req.path = "/ws";
  req.headers = {{"host", "lab.example.org"}, {"cookie", "grasplab_session=" + token}};
  auto who = srv.app->authenticate_upgrade(req);
  ASSERT_TRUE(who.ok()) << who.error().to_string();
  EXPECT_EQ(who->username, "wendy");
  EXPECT_EQ(who->role, "participant");
  // bearer token for scripts
  HttpRequest bearer = req;
  bearer.headers = {{"authorization", "Bearer " + token}};
  EXPECT_TRUE(srv.app->authenticate_upgrade(bearer).ok());
  // a foreign page
  HttpRequest foreign = req;
  foreign.headers.emplace_back("origin", "https://evil.example");
  auto bad = srv.app->authenticate_upgrade(foreign);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, "bad_origin");
  // the lab's own page
  HttpRequest own = req;
  own.headers.emplace_back("origin", "https://lab.example.org");
  EXPECT_TRUE(srv.app->authenticate_upgrade(own).ok());
  // no or a forged session
  HttpRequest none;
  EXPECT_EQ(srv.app->authenticate_upgrade(none).error().code, "unauthenticated");
  HttpRequest forged = req;
  forged.headers = {{"cookie", "grasplab_session=forged"}};
  EXPECT_EQ(srv.app->authenticate_upgrade(forged).error().code, "unauthenticated");
  // after logout the session no longer opens a live session
  ASSERT_EQ(c->post("/api/auth/logout").status, 200);
  EXPECT_FALSE(srv.app->authenticate_upgrade(req).ok());
}

}  // namespace
}  // namespace grasplab::server::testing
