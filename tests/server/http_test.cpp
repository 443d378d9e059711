// The HTTP layer against a real server on an ephemeral port: health and
// metrics, static files, limits (413), malformed requests, timeouts, TLS.
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>

#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rsa.h>
#include <openssl/x509.h>

#include "test_server.hpp"

namespace grasplab::server::testing {
namespace {

namespace fs = std::filesystem;

TEST_F(ServerTest, HealthzAndMetrics) {
  auto c = srv.client();
  auto r = c->get("/healthz");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.j()["status"], "ok");
  EXPECT_EQ(c->get("/api/nope").status, 404);
  auto m = c->get("/metrics");
  ASSERT_EQ(m.status, 200);
  EXPECT_NE(m.header("content-type").find("text/plain"), std::string::npos);
  // the requests above are counted by route pattern and status
  EXPECT_NE(m.body.find(
                "grasplab_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 1"),
            std::string::npos)
      << m.body;
  EXPECT_NE(m.body.find("grasplab_http_connections_active"), std::string::npos);
  EXPECT_NE(m.body.find("grasplab_participant_sessions_active"), std::string::npos);
}

TEST_F(ServerTest, UnknownRouteAndWrongMethodAreJsonErrors) {
  auto c = srv.client();
  auto r = c->get("/api/definitely/not/here");
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(r.error_code(), "not_found");
  r = c->send("PUT", "/api/auth/login", "{}");
  EXPECT_EQ(r.status, 405);
  EXPECT_EQ(r.error_code(), "method_not_allowed");
  EXPECT_EQ(r.header("allow"), "POST");
}

class StaticFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root = srv.dir / "web";
    fs::create_directories(root / "js");
    std::ofstream(root / "index.html") << "<h1>grasplab</h1>";
    std::ofstream(root / "js" / "app.js") << "console.log(1);";
    std::ofstream(root / ".secret") << "hidden";
    std::ofstream(srv.dir / "outside.txt") << "outside";
    fs::create_symlink(srv.dir / "outside.txt", root / "link.txt");
    auto cfg = srv.default_config();
    cfg.web_root = root.string();
    srv.start(cfg);
  }
  TestServer srv;
  fs::path root;
};

TEST_F(StaticFilesTest, ServesFilesWithTypesEtagsAndIndex) {
  auto c = srv.client();
  auto r = c->get("/");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "<h1>grasplab</h1>");
  EXPECT_EQ(r.header("content-type"), "text/html; charset=utf-8");
  r = c->get("/js/app.js");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.header("content-type"), "text/javascript; charset=utf-8");
  const std::string etag = r.header("etag");
  ASSERT_FALSE(etag.empty());
  auto again = c->send("GET", "/js/app.js", "", {{"If-None-Match", etag}});
  EXPECT_EQ(again.status, 304);
  EXPECT_TRUE(again.body.empty());
  auto head = c->send("HEAD", "/js/app.js", "");
  EXPECT_EQ(head.status, 200);
  EXPECT_TRUE(head.body.empty());
  EXPECT_EQ(head.header("content-length"), std::to_string(std::string("console.log(1);").size()));
}

TEST_F(StaticFilesTest, RefusesTraversalHiddenFilesAndSymlinksOut) {
  auto c = srv.client();
  for (const char* p : {"/../outside.txt", "/js/../../outside.txt", "/%2e%2e/outside.txt",
                        "/.secret", "/link.txt", "/js/..%2F..%2Foutside.txt", "/nope.html"}) {
    auto r = c->get(p);
    EXPECT_EQ(r.status, 404) << p << " -> " << r.body;
    EXPECT_EQ(r.body.find("outside"), std::string::npos) << p;
    EXPECT_EQ(r.body.find("hidden"), std::string::npos) << p;
  }
  // raw request with a literal "..": still refused
  auto raw =
      c->http.raw("GET /js/../../outside.txt HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  ASSERT_TRUE(raw.ok());
  EXPECT_EQ(raw->find("outside\r\n"), std::string::npos);
  EXPECT_NE(raw->find("404"), std::string::npos);
}

class LimitsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    HttpServerOptions o;
    o.max_body_bytes = 4096;
    o.max_header_bytes = 2048;
    o.request_timeout_ms = 400;
    srv.start(srv.default_config(), o);
  }
  TestServer srv;
};

TEST_F(LimitsTest, OversizeBodyIs413AndNothingStored) {
  auto c = srv.signed_in("rita", "researcher");
  const std::string big = "{\"name\":\"" + std::string(5000, 'x') + "\"}";
  auto r = c->post("/api/studies", big);
  EXPECT_EQ(r.status, 413);
  EXPECT_EQ(r.error_code(), "body_too_large");
  auto db = srv.open_db();
  EXPECT_EQ(db->studies().list_studies()->size(), 0u);
  // the server keeps serving (a new connection)
  auto c2 = srv.client();
  EXPECT_EQ(c2->get("/healthz").status, 200);
}

TEST_F(LimitsTest, OversizeHeadersAre413) {
  auto c = srv.client();
  auto r = c->send("GET", "/healthz", "", {{"X-Big", std::string(4000, 'a')}});
  EXPECT_EQ(r.status, 413);
  EXPECT_EQ(r.error_code(), "header_too_large");
}

TEST_F(LimitsTest, MalformedHttpIs400) {
  auto c = srv.client();
  auto raw = c->http.raw("GARBAGE\r\n\r\n");
  ASSERT_TRUE(raw.ok()) << raw.error().to_string();
  EXPECT_NE(raw->find("400"), std::string::npos) << *raw;
  EXPECT_NE(raw->find("malformed_http"), std::string::npos) << *raw;
}

TEST_F(LimitsTest, SlowClientIsCutOffAfterTheRequestTimeout) {
  auto c = srv.client();
  const auto t0 = std::chrono::steady_clock::now();
  // an unfinished request: the server closes the connection at its timeout
  auto raw = c->http.raw("GET /healthz HTTP/1.1\r\nHost: x\r\n");
  const auto waited = std::chrono::steady_clock::now() - t0;
  EXPECT_LT(waited, std::chrono::seconds(10));
  if (raw.ok()) {
    EXPECT_EQ(raw->find("200 OK"), std::string::npos);
  }
  EXPECT_EQ(srv.client()->get("/healthz").status, 200);
}

TEST_F(ServerTest, KeepAliveServesManyRequestsOnOneConnection) {
  auto c = srv.client();
  for (int i = 0; i < 50; ++i) ASSERT_EQ(c->get("/healthz").status, 200);
  auto m = c->get("/metrics");
  EXPECT_NE(m.body.find("route=\"/healthz\",status=\"200\"} 50"), std::string::npos);
}

TEST(ServerOptions, ConnectionsOverTheLimitAreClosedAndCounted) {
  Metrics metrics;
  HttpServerOptions o;
  o.max_connections = 2;
  o.log = [](const std::string&) {};
  HttpServer s(
      o,
      [](const HttpRequest&) {
        return HttpResponse{200, {}, "text/plain", "ok", {}};
      },
      &metrics);
  auto p = s.start();
  ASSERT_TRUE(p.ok());
  HttpClient a("127.0.0.1", *p), b("127.0.0.1", *p);
  ASSERT_EQ(a.request("GET", "/").value().status, 200);  // both stay open (keep-alive)
  ASSERT_EQ(b.request("GET", "/").value().status, 200);
  HttpClient c("127.0.0.1", *p, ClientOptions{false, 2000, 1 << 20});
  EXPECT_FALSE(c.request("GET", "/").ok());
  EXPECT_GE(metrics.value("grasplab_http_connections_rejected_total"), 1.0);
  // a freed connection makes room again
  a.close();
  bool served = false;
  for (int i = 0; i < 50 && !served; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    auto r = c.request("GET", "/");
    served = r.ok() && r->status == 200;
  }
  EXPECT_TRUE(served);
}

TEST(ServerOptions, BadAddressAndTakenPortAreErrors) {
  HttpServerOptions bad_opt;
  bad_opt.address = "not-an-ip";
  HttpServer bad(bad_opt, [](const HttpRequest&) { return HttpResponse{}; });
  auto r = bad.start();
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "address");
  HttpServer a({}, [](const HttpRequest&) { return HttpResponse{}; });
  auto pa = a.start();
  ASSERT_TRUE(pa.ok());
  HttpServerOptions same;
  same.port = *pa;
  HttpServer b(same, [](const HttpRequest&) { return HttpResponse{}; });
  // SO_REUSEADDR does not allow two listeners on one port
  auto pb = b.start();
  EXPECT_FALSE(pb.ok());
}

TEST(ServerOptions, HandlerExceptionBecomes500AndServerGoesOn) {
  HttpServerOptions quiet;
  quiet.log = [](const std::string&) {};
  HttpServer s(quiet, [](const HttpRequest& r) -> HttpResponse {
    if (r.path == "/boom") throw std::runtime_error("bug");
    return HttpResponse{200, {}, "text/plain", "fine", {}};
  });
  auto p = s.start();
  ASSERT_TRUE(p.ok());
  HttpClient c("127.0.0.1", *p);
  auto r = c.request("GET", "/boom");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->status, 500);
  EXPECT_NE(r->body.find("\"internal\""), std::string::npos);
  r = c.request("GET", "/ok");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->body, "fine");
}

// Writes a new RSA key (PEM) and, when cert_path is not empty, a self-signed
// certificate for CN=localhost valid for one day. True on success.
bool make_key_and_cert(const fs::path& key_path, const fs::path& cert_path) {
  EVP_PKEY* pkey = EVP_RSA_gen(2048);
  if (!pkey) return false;
  bool ok = true;
  if (FILE* f = std::fopen(key_path.c_str(), "wb")) {
    ok = PEM_write_PrivateKey(f, pkey, nullptr, nullptr, 0, nullptr, nullptr) == 1;
    std::fclose(f);
  } else {
    ok = false;
  }
  if (ok && !cert_path.empty()) {
    X509* x = X509_new();
    ASN1_INTEGER_set(X509_get_serialNumber(x), 1);
    X509_gmtime_adj(X509_getm_notBefore(x), 0);
    X509_gmtime_adj(X509_getm_notAfter(x), 24 * 3600);
    X509_set_pubkey(x, pkey);
    X509_NAME* name = X509_get_subject_name(x);
    X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_ASC,
                               reinterpret_cast<const unsigned char*>("localhost"), -1, -1, 0);
    X509_set_issuer_name(x, name);
    ok = X509_sign(x, pkey, EVP_sha256()) > 0;
    if (FILE* f = std::fopen(cert_path.c_str(), "wb")) {
      ok = ok && PEM_write_X509(f, x) == 1;
      std::fclose(f);
    } else {
      ok = false;
    }
    X509_free(x);
  }
  EVP_PKEY_free(pkey);
  return ok;
}

// TLS: a self-signed certificate made with the OpenSSL API.
TEST(Tls, ServesHttpsWithSecureCookies) {
  TestServer srv;
  const auto cert = srv.dir / "cert.pem";
  const auto key = srv.dir / "key.pem";
  ASSERT_TRUE(make_key_and_cert(key, cert));
  HttpServerOptions o;
  o.tls_cert_file = cert.string();
  o.tls_key_file = key.string();
  srv.start(srv.default_config(), o);
  EXPECT_TRUE(srv.http->tls());
  srv.make_user("tess", "researcher");
  ApiClient c(srv.port, /*tls=*/true);
  auto r = c.get("/healthz");
  ASSERT_EQ(r.status, 200) << r.body;
  auto login = c.login("tess", "correct horse battery");
  ASSERT_EQ(login.status, 200) << login.body;
  const std::string cookie = login.header("set-cookie");
  EXPECT_NE(cookie.find("; Secure"), std::string::npos) << cookie;
  EXPECT_NE(cookie.find("HttpOnly"), std::string::npos);
  EXPECT_EQ(c.get("/api/auth/me").status, 200);
  // plain HTTP to the TLS port gets no HTTP answer
  ApiClient plain(srv.port, false);
  EXPECT_NE(plain.get("/healthz").status, 200);
  // a key that does not match the certificate is refused at start
  const auto key2 = srv.dir / "key2.pem";
  ASSERT_TRUE(make_key_and_cert(key2, {}));
  HttpServerOptions wrong = o;
  wrong.tls_key_file = key2.string();
  HttpServer bad(wrong, [](const HttpRequest&) { return HttpResponse{}; });
  auto st = bad.start();
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().code, "tls_error");
}

}  // namespace
}  // namespace grasplab::server::testing
