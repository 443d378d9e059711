// Test helper: a real grasplab server (App + HttpServer) on 127.0.0.1 with
// an ephemeral port, a SQLite file in a fresh temp directory, a ManualClock,
// and API clients that sign in and send the CSRF token.
#pragma once

#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "grasplab/bots/http_client.hpp"
#include "grasplab/core/clock.hpp"
#include "grasplab/server/app.hpp"
#include "grasplab/server/http_server.hpp"
#include "grasplab/storage/sqlite_store.hpp"

namespace grasplab::server::testing {

using json = nlohmann::json;
// the HTTP client the tests talk to the server with (a bots/ part)
using bots::ClientOptions;
using bots::ClientResponse;
using bots::HttpClient;

struct Reply {
  int status = 0;  // -1 = transport error
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  json j() const;  // parsed body ({} when not JSON)
  std::string error_code() const;
  std::string error_field() const;
  std::string header(const std::string& lower) const;
};

class ApiClient {
 public:
  ApiClient(std::uint16_t port, bool tls = false);
  Reply get(const std::string& path);
  Reply post(const std::string& path, const std::string& body = "{}");
  Reply post(const std::string& path, const json& body) { return post(path, body.dump()); }
  Reply patch(const std::string& path, const json& body);
  Reply del(const std::string& path);
  Reply send(const std::string& method, const std::string& path, const std::string& body,
             std::vector<std::pair<std::string, std::string>> headers = {}, bool with_csrf = true);
  // Signs in; stores the CSRF token. Returns the login reply.
  Reply login(const std::string& username, const std::string& password);
  std::string csrf;
  HttpClient http;
};

class TestServer {
 public:
  TestServer();
  ~TestServer();
  // Fast test defaults: kdf min, 4 handler threads, manual clock.
  AppConfig default_config();
  void start(AppConfig config, HttpServerOptions http = {});
  void start() { start(default_config()); }
  void stop();

  // Creates an account directly in the database.
  std::int64_t make_user(const std::string& username, const std::string& role,
                         const std::string& password = "correct horse battery");
  // A client signed in as a new account with that role.
  std::unique_ptr<ApiClient> signed_in(const std::string& username, const std::string& role);
  std::unique_ptr<ApiClient> client(bool tls = false) {
    return std::make_unique<ApiClient>(port, tls);
  }
  // A second connection to the database, for checking what was stored.
  std::unique_ptr<storage::Store> open_db();
  std::vector<std::string> log_lines();

  std::filesystem::path dir;
  std::string db_path;
  ManualClock clock;
  std::unique_ptr<App> app;
  std::unique_ptr<HttpServer> http;
  std::uint16_t port = 0;

 private:
  std::mutex log_mu_;
  std::vector<std::string> log_;
};

// The fixture most tests use: a started server.
class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override { srv.start(); }
  TestServer srv;
};

}  // namespace grasplab::server::testing
