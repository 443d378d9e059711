// The authorization matrix: every route of the server's route table x every
// role {anonymous, participant, researcher, admin}. The expected rule of
// each route is written here independently of the server; a route that is
// added without a rule here (or without a rule in the server) fails.
#include <map>
#include <regex>

#include "test_server.hpp"

namespace grasplab::server::testing {
namespace {

enum class Who { anonymous, participant, researcher, admin };
const char* name(Who w) {
  switch (w) {
    case Who::anonymous:
      return "anonymous";
    case Who::participant:
      return "participant";
    case Who::researcher:
      return "researcher";
    case Who::admin:
      return "admin";
  }
  return "?";
}

// The rules as the product decides them (docs/api.md).
const std::map<std::string, Access>& expected_rules() {
  static const std::map<std::string, Access> rules = {
      {"GET /healthz", Access::public_},
      {"GET /metrics", Access::public_},
      {"GET /{path...}", Access::public_},
      {"POST /api/auth/register", Access::public_},
      {"POST /api/auth/login", Access::public_},
      {"POST /api/auth/logout", Access::authenticated},
      {"GET /api/auth/me", Access::authenticated},
      {"POST /api/auth/password", Access::authenticated},
      {"POST /api/auth/reset-request", Access::public_},
      {"POST /api/auth/reset", Access::public_},
      {"GET /api/admin/users", Access::admin},
      {"POST /api/admin/users", Access::admin},
      {"PATCH /api/admin/users/{id}", Access::admin},
      {"POST /api/admin/users/{id}/reset-token", Access::admin},
      {"GET /api/admin/routes", Access::admin},
      {"GET /api/studies", Access::researcher},
      {"POST /api/studies", Access::researcher},
      {"GET /api/studies/{id}", Access::researcher},
      {"PATCH /api/studies/{id}", Access::researcher},
      {"GET /api/studies/{id}/conditions", Access::researcher},
      {"POST /api/studies/{id}/conditions", Access::researcher},
      {"PATCH /api/conditions/{id}", Access::researcher},
      {"GET /api/studies/{id}/assignments", Access::researcher},
      {"GET /api/studies/{id}/sessions", Access::researcher},
      {"POST /api/sessions/{id}/end", Access::researcher},
      {"GET /api/studies/{id}/leaderboard", Access::authenticated},
      {"GET /api/environments", Access::researcher},
      {"POST /api/environments", Access::researcher},
      {"GET /api/environments/{id}", Access::researcher},
      {"POST /api/studies/{id}/slots", Access::researcher},
      {"GET /api/studies/{id}/slots", Access::researcher},
      {"DELETE /api/slots/{id}", Access::researcher},
      {"GET /api/studies/{id}/open-slots", Access::participant},
      {"POST /api/slots/{id}/book", Access::participant},
      {"GET /api/me/appointments", Access::participant},
      {"DELETE /api/appointments/{id}", Access::participant},
      {"GET /api/me/session", Access::participant},
      {"POST /api/studies/{id}/enter", Access::participant},
      {"POST /api/me/finish", Access::participant},
      {"POST /api/studies/{id}/queue", Access::participant},
      {"GET /api/queue/{id}", Access::participant},
      {"DELETE /api/queue/{id}", Access::participant},
      {"GET /api/studies/{id}/queue", Access::researcher},
      {"POST /api/studies/{id}/links", Access::researcher},
      {"GET /api/studies/{id}/links", Access::researcher},
      {"GET /p/{token}", Access::public_},
      {"POST /api/participant/enter", Access::public_},
      {"GET /s/{token}", Access::public_},
      {"POST /api/studies/{id}/open-link", Access::researcher},
      {"DELETE /api/studies/{id}/open-link", Access::researcher},
      {"GET /api/studies/{id}/participants", Access::researcher},
      {"POST /api/me/consent", Access::participant},
      {"GET /api/probe", Access::authenticated},
      {"GET /api/studies/{id}/export", Access::researcher},
      {"GET /api/studies/{id}/events.csv", Access::researcher},
      {"GET /api/studies/{id}/metrics.csv", Access::researcher},
      {"GET /api/studies/{id}/demonstrations", Access::researcher},
      {"GET /api/demonstrations/{id}", Access::researcher},
      {"GET /api/demonstrations/{id}/pcd", Access::researcher},
      // researcher pages (server/src/app_research.cpp)
      {"GET /api/sessions/{id}", Access::researcher},
      {"GET /api/sessions/{id}/events", Access::researcher},
      {"GET /api/studies/{id}/event-log", Access::researcher},
      {"GET /api/demonstrations", Access::researcher},
      {"POST /api/demonstrations/import", Access::researcher},
      {"GET /api/demonstrations/{id}/cloud", Access::researcher},
      {"GET /api/demonstrations/{id}/image", Access::researcher},
      {"GET /api/models", Access::researcher},
      {"GET /api/models/{id}/cloud", Access::researcher},
      {"GET /api/learning/runs", Access::researcher},
      {"GET /api/learning/runs/{id}", Access::researcher},
      {"GET /api/learning/runs/{id}/report", Access::researcher},
      {"GET /api/merge-pairs", Access::researcher},
      {"GET /api/merge-pairs/{id}", Access::researcher},
      {"POST /api/merge-pairs/{id}/label", Access::researcher},
      // the object library (server/src/app_objects.cpp)
      {"POST /api/objects", Access::researcher},
      {"GET /api/objects", Access::researcher},
      {"GET /api/objects/{id}", Access::researcher},
      {"GET /api/objects/{id}/previews/{n}", Access::researcher},
      {"DELETE /api/objects/{id}", Access::researcher},
      {"POST /api/object-sets", Access::researcher},
      {"GET /api/object-sets", Access::researcher},
      {"GET /api/object-sets/{id}", Access::researcher},
      {"DELETE /api/object-sets/{id}", Access::researcher},
  };
  return rules;
}

bool allows(Access a, Who w) {
  switch (a) {
    case Access::undeclared:
      return false;
    case Access::public_:
      return true;
    case Access::authenticated:
      return w != Who::anonymous;
    case Access::participant:
      return w == Who::participant;
    case Access::researcher:
      return w == Who::researcher || w == Who::admin;
    case Access::admin:
      return w == Who::admin;
  }
  return false;
}

std::string concrete_path(const std::string& pattern) {
  std::string p = std::regex_replace(pattern, std::regex(R"(\{path\.\.\.\})"), "index.html");
  p = std::regex_replace(p, std::regex(R"(\{token\})"), "not-a-real-token");
  return std::regex_replace(p, std::regex(R"(\{[a-z_]+\})"), "1");
}

TEST_F(ServerTest, EveryRouteHasTheDeclaredRuleForEveryRole) {
  const auto routes = srv.app->routes();
  ASSERT_FALSE(routes.empty());
  // both directions: server routes have a rule here, rules here have a route
  std::map<std::string, bool> seen;
  for (const auto& r : routes) {
    const std::string key = r.method + " " + r.pattern;
    EXPECT_NE(r.access, Access::undeclared) << key << " has no access rule in the server";
    auto it = expected_rules().find(key);
    ASSERT_NE(it, expected_rules().end())
        << key << " is a route without a rule in the authorization matrix test";
    EXPECT_EQ(to_string(r.access), to_string(it->second)) << key;
    seen[key] = true;
  }
  for (const auto& [key, rule] : expected_rules())
    EXPECT_TRUE(seen.count(key)) << key << " is in the matrix but not served";

  std::map<Who, std::unique_ptr<ApiClient>> clients;
  auto sign_in_all = [&] {
    clients[Who::anonymous] = srv.client();
    for (Who w : {Who::participant, Who::researcher, Who::admin}) {
      clients[w] = srv.client();
      ASSERT_EQ(clients[w]->login(std::string("matrix_") + name(w), "correct horse battery").status,
                200);
    }
  };
  for (Who w : {Who::participant, Who::researcher, Who::admin})
    srv.make_user(std::string("matrix_") + name(w), name(w));
  sign_in_all();

  int checked = 0;
  for (const auto& r : routes) {
    const std::string path = concrete_path(r.pattern);
    for (Who w : {Who::anonymous, Who::participant, Who::researcher, Who::admin}) {
      const bool allowed = allows(r.access, w);
      const auto reply = clients[w]->send(r.method, path, r.state_changing() ? "{}" : "");
      const std::string what = r.method + " " + path + " as " + name(w) + " -> " +
                               std::to_string(reply.status) + " " + reply.body.substr(0, 200);
      ASSERT_GT(reply.status, 0) << what;
      EXPECT_LT(reply.status, 500) << what;
      const std::string code = reply.error_code();
      if (allowed) {
        // reached the handler: any answer but an access refusal
        EXPECT_NE(reply.status, 401) << what;
        EXPECT_NE(code, "forbidden") << what;
        EXPECT_NE(code, "csrf") << what;
        EXPECT_NE(code, "bad_origin") << what;
      } else if (w == Who::anonymous) {
        EXPECT_EQ(reply.status, 401) << what;
        EXPECT_EQ(code, "unauthenticated") << what;
      } else {
        EXPECT_EQ(reply.status, 403) << what;
        EXPECT_EQ(code, "forbidden") << what;
      }
      ++checked;
      // logging out ends that role's session: sign everyone in again
      if (r.pattern == "/api/auth/logout" && allowed) sign_in_all();
    }
  }
  EXPECT_EQ(checked, static_cast<int>(routes.size()) * 4);
}

}  // namespace
}  // namespace grasplab::server::testing
