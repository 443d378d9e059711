// Password hashing under attack, against a real server on an ephemeral
// port: hashing runs on its own bounded pool (503 busy when full) so the
// handler pool keeps serving; reset tokens are checked before anything is
// hashed; register and reset are limited per client address; parallel
// wrong passwords cannot pass the per-account login limit.
#include <atomic>
#include <condition_variable>
#include <latch>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "test_server.hpp"

namespace grasplab::server::testing {
namespace {

using namespace std::chrono_literals;

// Holds the hashing pool's threads until opened: what the server does while
// its hashing is saturated, without depending on how fast a hash is.
class HashGate {
 public:
  std::function<void()> hook() {
    return [this] {
      std::unique_lock lock(mu_);
      ++entered_;
      cv_.notify_all();
      cv_.wait(lock, [&] { return open_; });
    };
  }
  bool wait_entered(int n) {
    std::unique_lock lock(mu_);
    return cv_.wait_for(lock, 120s, [&] { return entered_ >= n; });
  }
  void open() {
    std::lock_guard lock(mu_);
    open_ = true;
    cv_.notify_all();
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  int entered_ = 0;
  bool open_ = false;
};

// Statuses of requests answered so far, for waiting on a count.
class Tally {
 public:
  void add(int status) {
    std::lock_guard lock(mu_);
    ++by_status_[status];
    ++total_;
    cv_.notify_all();
  }
  bool wait_count(int status, int n) {
    std::unique_lock lock(mu_);
    return cv_.wait_for(lock, 120s, [&] { return by_status_[status] >= n; });
  }
  int count(int status) {
    std::lock_guard lock(mu_);
    return by_status_[status];
  }
  int total() {
    std::lock_guard lock(mu_);
    return total_;
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<int, int> by_status_;
  int total_ = 0;
};

TEST(PasswordHashing, ASaturatedHashPoolAnswersBusyAndEverythingElseStillAnswers) {
  TestServer srv;
  HashGate gate;
  auto cfg = srv.default_config();
  cfg.hash_threads = 1;
  cfg.hash_queue = 1;
  cfg.hashing_per_ip = RateLimit{1000, 60'000};
  cfg.before_hash = gate.hook();
  srv.start(cfg);
  srv.make_user("rita", "participant");

  // six registrations at once: one hashes (held), one waits in the queue,
  // four are refused busy at once
  constexpr int kRegistrations = 6;
  Tally reg;
  std::vector<std::thread> threads;
  std::latch go(kRegistrations);
  std::mutex bodies_mu;
  std::vector<std::string> busy_bodies;
  for (int i = 0; i < kRegistrations; ++i)
    threads.emplace_back([&, i] {
      auto c = srv.client();
      go.arrive_and_wait();
      Reply r = c->post("/api/auth/register", json{{"username", "walkin" + std::to_string(i)},
                                                   {"password", "a long enough password"}});
      if (r.status == 503) {
        std::lock_guard lock(bodies_mu);
        busy_bodies.push_back(r.error_code() + " retry-after " + r.header("retry-after"));
      }
      reg.add(r.status);
    });
  ASSERT_TRUE(gate.wait_entered(1));
  ASSERT_TRUE(reg.wait_count(503, kRegistrations - 2)) << reg.total() << " answered";
  {
    std::lock_guard lock(bodies_mu);
    for (const std::string& b : busy_bodies) EXPECT_EQ(b, "busy retry-after 2");
  }

  // while the hashing is saturated: liveness, reads and bogus resets are
  // answered (a bogus token is refused before anything is hashed: 404,
  // never busy); a login needs the pool and is refused busy, not queued
  auto c = srv.client();
  Reply h = c->get("/healthz");
  EXPECT_EQ(h.status, 200) << h.body;
  // a public route that reads and writes the database but hashes nothing
  EXPECT_EQ(c->post("/api/auth/reset-request", json{{"username", "rita"}}).status, 202);
  constexpr int kResets = 12;
  Tally resets;
  {
    std::vector<std::thread> rs;
    std::latch start(kResets);
    for (int i = 0; i < kResets; ++i)
      rs.emplace_back([&, i] {
        auto rc = srv.client();
        start.arrive_and_wait();
        Reply r = rc->post("/api/auth/reset", json{{"token", "bogus-" + std::to_string(i)},
                                                   {"new_password", "new long password"}});
        resets.add(r.status);
      });
    for (std::thread& t : rs) t.join();
  }
  EXPECT_EQ(resets.count(404), kResets);
  EXPECT_EQ(c->get("/healthz").status, 200);
  Reply login = c->login("rita", "correct horse battery");
  EXPECT_EQ(login.status, 503) << login.body;
  EXPECT_EQ(login.error_code(), "busy");

  // the held hashes finish once the pool goes on
  gate.open();
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(reg.count(201), 2);
  EXPECT_EQ(reg.count(503), kRegistrations - 2);
  // the refused login did not count as a failed attempt: five wrong ones
  // are still allowed before the account locks
  for (int i = 0; i < 5; ++i) EXPECT_EQ(c->login("rita", "wrong password").status, 401) << i;
  EXPECT_EQ(c->login("rita", "correct horse battery").status, 429);
}

TEST(PasswordHashing, RegisterAndResetAreLimitedPerClientAddress) {
  TestServer srv;
  auto cfg = srv.default_config();
  cfg.hashing_per_ip = RateLimit{3, 60'000};
  srv.start(cfg);
  auto c = srv.client();
  for (int i = 0; i < 2; ++i)
    EXPECT_EQ(c->post("/api/auth/register", json{{"username", "new" + std::to_string(i)},
                                                 {"password", "a long enough password"}})
                  .status,
              201);
  // a bogus reset token counts too (guessing tokens from one address)
  EXPECT_EQ(c->post("/api/auth/reset", json{{"token", "guess-1"}, {"new_password", "new password"}})
                .status,
            404);
  Reply r = c->post("/api/auth/register",
                    json{{"username", "new9"}, {"password", "a long enough password"}});
  EXPECT_EQ(r.status, 429) << r.body;
  EXPECT_EQ(r.error_code(), "rate_limited");
  const int retry = std::stoi(r.header("retry-after"));
  EXPECT_GT(retry, 0);
  EXPECT_LE(retry, 60);
  r = c->post("/api/auth/reset", json{{"token", "guess-2"}, {"new_password", "new password"}});
  EXPECT_EQ(r.status, 429);
  // after the window the address may try again
  srv.clock.advance_ms(60'001);
  EXPECT_EQ(c->post("/api/auth/register",
                    json{{"username", "new9"}, {"password", "a long enough password"}})
                .status,
            201);
}

// Behind nginx every request comes from the proxy's address: with the proxy
// trusted, the per-address limit applies to each forwarded client; without
// it, X-Forwarded-For is ignored (a client cannot pick its own address).
// X-Forwarded-Proto https from the proxy marks the cookies Secure.
TEST(PasswordHashing, BehindATrustedProxyTheLimitIsPerForwardedClient) {
  for (bool trusted : {true, false}) {
    SCOPED_TRACE(trusted ? "proxy trusted" : "proxy not trusted");
    TestServer srv;
    auto cfg = srv.default_config();
    cfg.hashing_per_ip = RateLimit{2, 60'000};
    HttpServerOptions http;
    if (trusted) http.trusted_proxies = {*parse_ip_range("127.0.0.0/8")};
    srv.start(cfg, http);
    auto c = srv.client();
    int n = 0;
    auto reg = [&](const std::string& forwarded_for) {
      const json body{{"username", "user" + std::to_string(n++)},
                      {"password", "a long enough password"}};
      return c->send("POST", "/api/auth/register", body.dump(),
                     {{"X-Forwarded-For", forwarded_for}, {"X-Forwarded-Proto", "https"}});
    };
    EXPECT_EQ(reg("198.51.100.1").status, 201);
    EXPECT_EQ(reg("198.51.100.1").status, 201);
    EXPECT_EQ(reg("198.51.100.1").status, 429);
    // another client behind the same proxy, and one that forged an entry
    // to the left of the proxy's own
    EXPECT_EQ(reg("198.51.100.2").status, trusted ? 201 : 429);
    EXPECT_EQ(reg("203.0.113.7, 198.51.100.1").status, 429);
    const Reply r = reg("198.51.100.3");
    EXPECT_EQ(r.status, trusted ? 201 : 429) << r.body;
    // the client reached nginx over https: behind a trusted proxy the session
    // cookie is Secure; otherwise the header is not believed
    const Reply login =
        c->send("POST", "/api/auth/login",
                json{{"username", "user0"}, {"password", "a long enough password"}}.dump(),
                {{"X-Forwarded-For", "198.51.100.1"}, {"X-Forwarded-Proto", "https"}});
    ASSERT_EQ(login.status, 200) << login.body;
    EXPECT_EQ(login.header("set-cookie").find("Secure") != std::string::npos, trusted)
        << login.header("set-cookie");
    if (trusted) {
      // and the log names the client and the proxy
      bool logged = false;
      for (const std::string& line : srv.log_lines())
        logged = logged || line.find("198.51.100.3 via 127.0.0.1 POST") != std::string::npos;
      EXPECT_TRUE(logged);
    }
  }
}

TEST(PasswordHashing, ParallelWrongPasswordsNeverPassTheAccountLimit) {
  TestServer srv;
  auto cfg = srv.default_config();
  cfg.hash_threads = 2;
  cfg.hash_queue = 12;  // nothing refused busy: only the limiter decides
  srv.start(cfg);
  srv.make_user("lara", "participant");
  constexpr int kAttempts = 12;
  Tally t;
  std::vector<std::thread> threads;
  std::latch go(kAttempts);  // all start together
  for (int i = 0; i < kAttempts; ++i)
    threads.emplace_back([&] {
      auto c = srv.client();
      go.arrive_and_wait();
      t.add(c->login("lara", "wrong password").status);
    });
  for (std::thread& th : threads) th.join();
  // the documented limit: 5 failed sign-ins per account in the window;
  // each attempt reserved its place before hashing, so exactly 5 hashed
  EXPECT_EQ(t.count(401), 5);
  EXPECT_EQ(t.count(429), kAttempts - 5);
  EXPECT_EQ(srv.client()->login("lara", "correct horse battery").status, 429);
}

}  // namespace
}  // namespace grasplab::server::testing
