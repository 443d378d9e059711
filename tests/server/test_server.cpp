#include "test_server.hpp"

#include <algorithm>
#include <random>

namespace grasplab::server::testing {

namespace fs = std::filesystem;

json Reply::j() const {
  auto v = json::parse(body, nullptr, false);
  return v.is_discarded() ? json::object() : v;
}
std::string Reply::error_code() const {
  auto v = j();
  if (v.contains("error") && v["error"].contains("code")) return v["error"]["code"];
  return {};
}
std::string Reply::error_field() const {
  auto v = j();
  if (v.contains("error") && v["error"].contains("field")) return v["error"]["field"];
  return {};
}
std::string Reply::header(const std::string& lower) const {
  for (const auto& [k, v] : headers)
    if (k == lower) return v;
  return {};
}

ApiClient::ApiClient(std::uint16_t port, bool tls)
    : http("127.0.0.1", port, ClientOptions{tls, 30'000, 256u << 20}) {}

Reply ApiClient::send(const std::string& method, const std::string& path, const std::string& body,
                      std::vector<std::pair<std::string, std::string>> headers, bool with_csrf) {
  bool has_ct = false;
  for (auto& [k, v] : headers)
    if (k == "Content-Type") has_ct = true;
  if (!body.empty() && !has_ct) headers.emplace_back("Content-Type", "application/json");
  if (with_csrf && !csrf.empty()) headers.emplace_back("X-CSRF-Token", csrf);
  auto r = http.request(method, path, body, headers);
  Reply out;
  if (!r) {
    out.status = -1;
    out.body = r.error().to_string();
    return out;
  }
  out.status = r->status;
  out.body = std::move(r->body);
  out.headers = std::move(r->headers);
  return out;
}

Reply ApiClient::get(const std::string& path) {
  return send("GET", path, "");
}
Reply ApiClient::post(const std::string& path, const std::string& body) {
  return send("POST", path, body);
}
Reply ApiClient::patch(const std::string& path, const json& body) {
  return send("PATCH", path, body.dump());
}
Reply ApiClient::del(const std::string& path) {
  return send("DELETE", path, "");
}

Reply ApiClient::login(const std::string& username, const std::string& password) {
  auto r = send("POST", "/api/auth/login",
                json{{"username", username}, {"password", password}}.dump(), {}, false);
  if (r.status == 200) csrf = r.j().value("csrf_token", "");
  return r;
}

TestServer::TestServer() {
  std::random_device rd;
  dir = fs::temp_directory_path() /
        ("grasplab_server_test_" + std::to_string(::getpid()) + "_" + std::to_string(rd()));
  fs::create_directories(dir);
  db_path = (dir / "lab.db").string();
}

TestServer::~TestServer() {
  stop();
  std::error_code ec;
  fs::remove_all(dir, ec);
}

AppConfig TestServer::default_config() {
  AppConfig c;
  c.db_path = db_path;
  c.kdf = KdfStrength::min;
  c.clock = &clock;
  c.db_connections = 6;
  c.db_sync_full = false;
  c.log = [this](const std::string& line) {
    std::lock_guard lock(log_mu_);
    log_.push_back(line);
  };
  return c;
}

void TestServer::start(AppConfig config, HttpServerOptions opt) {
  // as serve does: more handler threads than can wait for hashing
  opt.handler_threads = std::max(opt.handler_threads, hashing_handler_threads(config) + 2);
  auto a = App::create(std::move(config));
  ASSERT_TRUE(a.ok()) << a.error().to_string();
  app = std::move(a.value());
  opt.address = "127.0.0.1";
  opt.port = 0;
  if (opt.handler_threads < 4) opt.handler_threads = 4;
  opt.log = [this](const std::string& line) {
    std::lock_guard lock(log_mu_);
    if (log_.size() < 100'000) log_.push_back("request: " + line);
  };
  App* raw = app.get();
  http = std::make_unique<HttpServer>(
      opt, [raw](const HttpRequest& r) { return raw->handle(r); }, &raw->metrics());
  auto p = http->start();
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  port = *p;
  ASSERT_NE(port, 0);
}

void TestServer::stop() {
  if (http) http->stop();
  http.reset();
  app.reset();
}

std::int64_t TestServer::make_user(const std::string& username, const std::string& role,
                                   const std::string& password) {
  auto id = create_user_in_db(db_path, username, username + "@example.org", role, password,
                              KdfStrength::min);
  EXPECT_TRUE(id.ok()) << id.error().to_string();
  return id.ok() ? *id : 0;
}

std::unique_ptr<ApiClient> TestServer::signed_in(const std::string& username,
                                                 const std::string& role) {
  make_user(username, role);
  auto c = client();
  auto r = c->login(username, "correct horse battery");
  EXPECT_EQ(r.status, 200) << r.body;
  return c;
}

std::unique_ptr<storage::Store> TestServer::open_db() {
  auto s = storage::open_sqlite_store(db_path);
  EXPECT_TRUE(s.ok()) << s.error().to_string();
  return s.ok() ? std::move(s.value()) : nullptr;
}

std::vector<std::string> TestServer::log_lines() {
  std::lock_guard lock(log_mu_);
  return log_;
}

}  // namespace grasplab::server::testing
