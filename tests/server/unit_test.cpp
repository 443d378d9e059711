// Unit tests of the server's building blocks without a network: security
// primitives, rate limiter, router, request helpers, config, metrics.
#include <gtest/gtest.h>

#include <set>

#include "grasplab/core/clock.hpp"
#include "grasplab/server/config.hpp"
#include "grasplab/server/environment_pool.hpp"
#include "grasplab/server/forwarded.hpp"
#include "grasplab/server/http_types.hpp"
#include "grasplab/server/metrics.hpp"
#include "grasplab/server/rate_limiter.hpp"
#include "grasplab/server/security.hpp"
#include "json_util.hpp"
#include "router.hpp"

namespace grasplab::server {
namespace {

TEST(Security, Argon2idHashVerifiesOnlyTheRightPassword) {
  PasswordHasher h(KdfStrength::min);
  auto a = h.hash("correct horse battery");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->rfind("$argon2id$", 0), 0u) << *a;
  EXPECT_TRUE(h.verify(*a, "correct horse battery"));
  EXPECT_FALSE(h.verify(*a, "correct horse batterY"));
  EXPECT_FALSE(h.verify("not a hash", "x"));
  EXPECT_FALSE(h.verify("", ""));
  // random salt: the same password hashes differently
  auto b = h.hash("correct horse battery");
  ASSERT_TRUE(b.ok());
  EXPECT_NE(*a, *b);
  // a hash with other costs asks for a rehash
  PasswordHasher strong(KdfStrength::interactive);
  EXPECT_TRUE(strong.needs_rehash(*a));
  EXPECT_FALSE(h.needs_rehash(*a));
}

TEST(Security, TokensAreRandomAndStoredAsDigests) {
  std::set<std::string> seen;
  for (int i = 0; i < 200; ++i) {
    auto t = random_token(32);
    EXPECT_EQ(t.size(), 43u);
    EXPECT_EQ(
        t.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_"),
        std::string::npos);
    EXPECT_TRUE(seen.insert(t).second);
  }
  // SHA-256 of "abc"
  EXPECT_EQ(token_digest("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const auto t = random_token();
  EXPECT_EQ(csrf_token_for(t), csrf_token_for(t));
  EXPECT_NE(csrf_token_for(t), csrf_token_for(random_token()));
  EXPECT_NE(csrf_token_for(t), t);
  EXPECT_TRUE(constant_time_equals("abc", "abc"));
  EXPECT_FALSE(constant_time_equals("abc", "abd"));
  EXPECT_FALSE(constant_time_equals("abc", "abcd"));
  const auto code = random_code(10);
  EXPECT_EQ(code.size(), 10u);
  EXPECT_EQ(code.find_first_of("01IO"), std::string::npos);
}

TEST(Forwarded, RangesParseAndBadOnesNameTheValue) {
  for (const char* ok : {"127.0.0.1", "10.0.0.0/8", "0.0.0.0/0", "::1", "fd00::/8", "[::1]"})
    EXPECT_TRUE(parse_ip_range(ok).ok()) << ok;
  for (const char* bad : {"", "localhost", "10.0.0.0/33", "::/129", "10.1.2.3/8", "10.0.0.0/",
                          "10.0.0.0/x", "1.2.3.4:80", "999.1.1.1"}) {
    auto r = parse_ip_range(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().code, "invalid_argument");
    EXPECT_EQ(r.error().field, "trusted_proxy");
    EXPECT_NE(r.error().message.find(bad), std::string::npos) << r.error().message;
  }
  std::vector<IpRange> lan{*parse_ip_range("10.0.0.0/8"), *parse_ip_range("fd00::/8")};
  EXPECT_TRUE(in_ranges("10.200.3.4", lan));
  EXPECT_TRUE(in_ranges("::ffff:10.1.2.3", lan));  // IPv4-mapped peer
  EXPECT_TRUE(in_ranges("fd12::7", lan));
  EXPECT_FALSE(in_ranges("11.0.0.1", lan));
  EXPECT_FALSE(in_ranges("fe80::1", lan));
  EXPECT_FALSE(in_ranges("not an address", lan));
}

TEST(Forwarded, TheClientIsTheRightMostAddressNoTrustedProxyWrote) {
  const std::vector<IpRange> proxies{*parse_ip_range("127.0.0.1"), *parse_ip_range("10.0.0.0/8")};
  // not from a proxy: the headers are ignored, whatever they say
  ClientAddress c = client_address("203.0.113.9", "198.51.100.1", "https", proxies);
  EXPECT_EQ(c.address, "203.0.113.9");
  EXPECT_FALSE(c.https);
  EXPECT_FALSE(c.via_proxy);
  // one proxy: the address it appended
  c = client_address("127.0.0.1", "198.51.100.1", "https", proxies);
  EXPECT_EQ(c.address, "198.51.100.1");
  EXPECT_TRUE(c.https);
  EXPECT_TRUE(c.via_proxy);
  // a forged entry on the left stays on the left; two of our proxies on the right
  c = client_address("127.0.0.1", "6.6.6.6, 198.51.100.1 ,10.1.1.1", "http", proxies);
  EXPECT_EQ(c.address, "198.51.100.1");
  EXPECT_FALSE(c.https);
  // garbage where the client should be: the last hop we can vouch for
  c = client_address("127.0.0.1", "<script>, 10.1.1.1", "", proxies);
  EXPECT_EQ(c.address, "10.1.1.1");
  // no header from a proxy: the proxy itself
  c = client_address("127.0.0.1", "", "", proxies);
  EXPECT_EQ(c.address, "127.0.0.1");
  // IPv6 in brackets
  c = client_address("127.0.0.1", "[2001:db8::5]", "HTTPS", proxies);
  EXPECT_EQ(c.address, "2001:db8::5");
  EXPECT_TRUE(c.https);
  // nobody trusted: nobody believed
  c = client_address("127.0.0.1", "198.51.100.1", "https", {});
  EXPECT_EQ(c.address, "127.0.0.1");
}

TEST(Config, TrustedProxiesComeFromTheConfigFileAndBadOnesAreNamed) {
  ServeConfig cfg;
  ASSERT_TRUE(apply_config_json(R"({"trusted_proxies":["127.0.0.1","10.0.0.0/8"]})", cfg).ok());
  ASSERT_EQ(cfg.http.trusted_proxies.size(), 2u);
  EXPECT_EQ(cfg.http.trusted_proxies[1].text, "10.0.0.0/8");
  Status st = apply_config_json(R"({"trusted_proxies":["nginx"]})", cfg);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().field, "trusted_proxies");
  EXPECT_NE(st.error().message.find("nginx"), std::string::npos);
  EXPECT_FALSE(apply_config_json(R"({"trusted_proxies":"127.0.0.1"})", cfg).ok());
}

TEST(RateLimiter, BlocksAfterLimitUntilWindowPasses) {
  ManualClock clock(1'000'000);
  RateLimiter rl(clock, RateLimit{3, 60'000});
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(rl.retry_after_s("a"), 0);
    rl.record("a");
  }
  EXPECT_EQ(rl.retry_after_s("a"), 60);
  EXPECT_EQ(rl.retry_after_s("b"), 0);  // other keys unaffected
  clock.advance_ms(30'000);
  EXPECT_EQ(rl.retry_after_s("a"), 30);
  clock.advance_ms(30'001);
  EXPECT_EQ(rl.retry_after_s("a"), 0);
  rl.record("a");
  rl.reset("a");
  EXPECT_EQ(rl.retry_after_s("a"), 0);
}

TEST(RateLimiter, MemoryIsBounded) {
  ManualClock clock;
  RateLimiter rl(clock, RateLimit{2, 60'000}, 100);
  for (int i = 0; i < 1000; ++i) {
    rl.record("k" + std::to_string(i));
    clock.advance_ms(1);
  }
  EXPECT_LE(rl.tracked_keys(), 100u);
}

TEST(Router, MatchesParamsExactFirstAndReports405) {
  Router r;
  auto h = [](RequestContext&) { return HttpResponse{}; };
  r.add("GET", "/api/studies/{id}", Access::researcher, "", h);
  r.add("GET", "/api/studies/new", Access::researcher, "", h);
  r.add("POST", "/api/studies", Access::researcher, "", h);
  r.add("GET", "/{path...}", Access::public_, "", h);
  auto m = r.match("GET", "/api/studies/17");
  ASSERT_NE(m.route, nullptr);
  EXPECT_EQ(m.route->info.pattern, "/api/studies/{id}");
  EXPECT_EQ(m.params.at("id"), "17");
  m = r.match("GET", "/api/studies/new");
  ASSERT_NE(m.route, nullptr);
  EXPECT_EQ(m.route->info.pattern, "/api/studies/new");
  m = r.match("HEAD", "/api/studies/3");
  ASSERT_NE(m.route, nullptr);
  m = r.match("DELETE", "/api/studies");
  EXPECT_EQ(m.route, nullptr);
  EXPECT_TRUE(m.method_mismatch);
  EXPECT_EQ(m.allowed_methods, "POST");
  m = r.match("GET", "/js/app.js");
  ASSERT_NE(m.route, nullptr);
  EXPECT_EQ(m.params.at("path"), "js/app.js");
  m = r.match("POST", "/nothing/here");
  EXPECT_EQ(m.route, nullptr);
  EXPECT_FALSE(m.method_mismatch);
}

TEST(HttpTypes, CookiesQueryAndPercentDecoding) {
  HttpRequest req;
  req.headers = {{"cookie", "a=1; grasplab_session=tok; b=2"}};
  req.query = "x=1&name=a%20b+c&empty=";
  EXPECT_EQ(req.cookie("grasplab_session").value_or(""), "tok");
  EXPECT_FALSE(req.cookie("missing").has_value());
  EXPECT_EQ(req.query_param("name").value_or(""), "a b c");
  EXPECT_EQ(req.query_param("empty").value_or("?"), "");
  EXPECT_FALSE(req.query_param("nope").has_value());
  EXPECT_EQ(percent_decode("/a%2Fb").value_or(""), "/a/b");
  EXPECT_FALSE(percent_decode("/a%2").has_value());
  EXPECT_FALSE(percent_decode("/a%zz").has_value());
  EXPECT_FALSE(percent_decode("/a%00b").has_value());
}

TEST(JsonBody, RejectsUnknownFieldsWrongTypesAndRanges) {
  auto bad = JsonBody::parse("{\"name\":", {"name"});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, "malformed_json");
  auto arr = JsonBody::parse("[1]", {"name"});
  ASSERT_FALSE(arr.ok());
  EXPECT_EQ(arr.error().code, "wrong_type");
  auto unk = JsonBody::parse("{\"name\":\"a\",\"evil\":1}", {"name"});
  ASSERT_FALSE(unk.ok());
  EXPECT_EQ(unk.error().code, "unknown_field");
  EXPECT_EQ(unk.error().field, "evil");
  auto b = JsonBody::parse("{\"name\":5,\"n\":1.5,\"m\":7,\"flag\":\"yes\"}",
                           {"name", "n", "m", "flag"});
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b->string("name", 1, 10).error().code, "wrong_type");
  EXPECT_EQ(b->integer("n", 0, 10).error().code, "wrong_type");
  EXPECT_EQ(b->integer("m", 0, 5).error().code, "out_of_range");
  EXPECT_EQ(b->boolean("flag").error().code, "wrong_type");
  EXPECT_EQ(b->string("absent", 1, 3, true).error().code, "missing_field");
  EXPECT_EQ(status_for(make_error("out_of_range", "")), 422);
  EXPECT_EQ(status_for(make_error("conflict", "")), 409);
  EXPECT_EQ(status_for(make_error("unknown_field", "")), 400);
}

TEST(Config, FileKeysAreStrictAndFlagsParse) {
  ServeConfig cfg;
  ASSERT_TRUE(apply_config_json(R"({"listen":"0.0.0.0:9000","kdf":"moderate","db":"x.db",
                                    "allowed_origins":["https://lab.example.org"]})",
                                cfg)
                  .ok());
  EXPECT_EQ(cfg.http.address, "0.0.0.0");
  EXPECT_EQ(cfg.http.port, 9000);
  EXPECT_EQ(cfg.app.kdf, KdfStrength::moderate);
  EXPECT_EQ(cfg.app.allowed_origins.size(), 1u);
  auto st = apply_config_json(R"({"lisen":"x"})", cfg);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().field, "lisen");
  EXPECT_FALSE(apply_config_json(R"({"io_threads":0})", cfg).ok());
  HttpServerOptions o;
  EXPECT_TRUE(parse_listen("[::1]:0", o).ok());
  EXPECT_EQ(o.address, "::1");
  EXPECT_FALSE(parse_listen("127.0.0.1:70000", o).ok());
  EXPECT_FALSE(parse_listen("nocolon", o).ok());
}

TEST(Metrics, RendersPrometheusText) {
  Metrics m;
  m.describe("x_total", "Things.", "counter");
  m.add("x_total", "route=\"/a\",status=\"200\"");
  m.add("x_total", "route=\"/a\",status=\"200\"");
  m.gauge_callback("y", "A gauge.", [] { return 3.0; });
  const auto text = m.render();
  EXPECT_NE(text.find("# TYPE x_total counter"), std::string::npos);
  EXPECT_NE(text.find("x_total{route=\"/a\",status=\"200\"} 2"), std::string::npos);
  EXPECT_NE(text.find("y 3"), std::string::npos);
  EXPECT_EQ(Metrics::escape_label("a\"b\\"), "a\\\"b\\\\");
}

TEST(EnvironmentPool, ReservationsAndHolders) {
  EnvironmentPool p;
  p.add(1);
  p.add(2);
  EXPECT_EQ(p.free_count(), 2u);
  EXPECT_TRUE(p.reserve(1, 100, 0));
  EXPECT_FALSE(p.reserve(1, 101, 0));
  EXPECT_FALSE(p.acquire(1, 5, 101));  // reserved for someone else
  EXPECT_TRUE(p.acquire(1, 5, 100));
  EXPECT_EQ(p.held_by(5).value_or(0), 1);
  EXPECT_EQ(p.first_free().value_or(0), 2);
  EXPECT_TRUE(p.reserve(2, 7, 0));
  EXPECT_EQ(p.expire_reservations(200'000, 120'000), 1u);
  EXPECT_EQ(p.free_count(), 1u);
  p.release(1);
  EXPECT_EQ(p.free_count(), 2u);
}

}  // namespace
}  // namespace grasplab::server
