// bench_http: requests/s and p50/p95 latency of the HTTP server for
//   - login (argon2id at the production cost "interactive", and at "min"
//     to show the server's own overhead), and
//   - "list sessions of a study" (a researcher's typical read, 100 rows),
// with N = 1, 4, 16 concurrent keep-alive clients against a server in the
// same process on 127.0.0.1. Prints a table; not a pass/fail test.
//
//   bench_http [--seconds S] [--handler-threads T]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "grasplab/bots/http_client.hpp"
#include "grasplab/server/app.hpp"
#include "grasplab/server/http_server.hpp"
#include "grasplab/storage/sqlite_store.hpp"

using namespace grasplab;
using namespace grasplab::server;
using grasplab::bots::HttpClient;
namespace fs = std::filesystem;

namespace {

struct Cell {
  std::size_t requests = 0;
  std::size_t errors = 0;
  double seconds = 0;
  double p50_ms = 0, p95_ms = 0;
};

double percentile(std::vector<double>& v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

// N clients, each sending `make_request` back to back for `seconds`.
template <class Setup, class Request>
Cell run(std::uint16_t port, int clients, double seconds, Setup setup, Request request) {
  std::vector<std::vector<double>> lat(clients);
  std::vector<std::size_t> errors(clients, 0);
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  std::atomic<int> ready{0};
  for (int i = 0; i < clients; ++i) {
    threads.emplace_back([&, i] {
      HttpClient c("127.0.0.1", port);
      std::string csrf = setup(c, i);
      ready++;
      while (ready.load() < clients) std::this_thread::yield();
      while (!stop.load()) {
        const auto t0 = std::chrono::steady_clock::now();
        const bool ok = request(c, i, csrf);
        lat[i].push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
        if (!ok) errors[i]++;
      }
    });
  }
  while (ready.load() < clients) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const auto t0 = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  stop = true;
  for (auto& t : threads) t.join();
  Cell cell;
  cell.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<double> all;
  for (int i = 0; i < clients; ++i) {
    all.insert(all.end(), lat[i].begin(), lat[i].end());
    cell.errors += errors[i];
  }
  cell.requests = all.size();
  cell.p50_ms = percentile(all, 0.50);
  cell.p95_ms = percentile(all, 0.95);
  return cell;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 3.0;
  int handler_threads = 2;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--seconds") == 0 && i + 1 < argc)
      seconds = std::atof(argv[++i]);
    else if (std::strcmp(argv[i], "--handler-threads") == 0 && i + 1 < argc)
      handler_threads = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr, "usage: bench_http [--seconds S] [--handler-threads T]\n");
      return 2;
    }
  }
  const fs::path dir =
      fs::temp_directory_path() / ("grasplab_bench_http_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string db = (dir / "bench.db").string();

  std::printf(
      "bench_http: loopback, %d I/O threads, %d handler threads, %.1f s per cell, %u cores\n", 2,
      handler_threads, seconds, std::thread::hardware_concurrency());
  std::printf("%-22s %-12s %4s %9s %9s %9s %9s %7s\n", "operation", "kdf", "N", "requests", "req/s",
              "p50 ms", "p95 ms", "errors");

  for (KdfStrength kdf : {KdfStrength::interactive, KdfStrength::min}) {
    const std::string kdf_name(to_string(kdf));
    const std::string dbk = db + "." + kdf_name;
    // accounts: 16 participants + 1 researcher; a study with 200 sessions
    for (int i = 0; i < 16; ++i)
      (void)create_user_in_db(dbk, "user" + std::to_string(i), "", "participant", "bench password",
                              kdf);
    (void)create_user_in_db(dbk, "researcher", "", "researcher", "bench password", kdf);
    std::int64_t study_id = 0;
    {
      auto store = storage::open_sqlite_store(dbk);
      if (!store) {
        std::fprintf(stderr, "open: %s\n", store.error().to_string().c_str());
        return 1;
      }
      auto& s = **store;
      storage::NewStudy ns;
      ns.name = "bench";
      ns.status = storage::StudyStatus::active;
      study_id = s.studies().create_study(ns)->id;
      storage::NewCondition nc;
      nc.study_id = study_id;
      nc.name = "full";
      nc.feedback = storage::FeedbackLevel::full;
      const auto cond = s.studies().create_condition(nc)->id;
      storage::NewEnvironment ne;
      ne.name = "env";
      const auto env = s.environments().create(ne)->id;
      auto seeded = s.transaction([&]() -> Status {
        for (int i = 0; i < 200; ++i) {
          storage::NewUser nu;
          nu.username = "participant" + std::to_string(i);
          nu.role = storage::Role::participant;
          auto u = s.users().create(nu);
          if (!u) return u.error();
          storage::NewParticipantSession ps;
          ps.user_id = u->id;
          ps.study_id = study_id;
          ps.condition_id = cond;
          ps.environment_id = env;
          ps.started_at_ms = 1'700'000'000'000 + i * 1000;
          if (auto r = s.sessions().start(ps); !r) return r.error();
        }
        return ok_status();
      });
      if (!seeded) {
        std::fprintf(stderr, "seeding: %s\n", seeded.error().to_string().c_str());
        return 1;
      }
    }
    AppConfig cfg;
    cfg.db_path = dbk;
    cfg.kdf = kdf;
    cfg.db_connections = handler_threads;
    cfg.login_per_ip = RateLimit{1'000'000, 1000};
    cfg.log = [](const std::string&) {};
    auto app = App::create(cfg);
    if (!app) {
      std::fprintf(stderr, "app: %s\n", app.error().to_string().c_str());
      return 1;
    }
    App* raw = app->get();
    HttpServerOptions opt;
    opt.handler_threads = handler_threads;
    opt.log = [](const std::string&) {};
    HttpServer server(
        opt, [raw](const HttpRequest& r) { return raw->handle(r); }, &raw->metrics());
    auto port = server.start();
    if (!port) {
      std::fprintf(stderr, "start: %s\n", port.error().to_string().c_str());
      return 1;
    }
    const std::string list_path =
        "/api/studies/" + std::to_string(study_id) + "/sessions?limit=100";
    for (int n : {1, 4, 16}) {
      auto login = run(
          *port, n, seconds, [](HttpClient&, int) { return std::string(); },
          [](HttpClient& c, int i, const std::string&) {
            auto r = c.request(
                "POST", "/api/auth/login",
                "{\"username\":\"user" + std::to_string(i) + "\",\"password\":\"bench password\"}",
                {{"Content-Type", "application/json"}});
            c.cookies().clear();
            return r.ok() && r->status == 200;
          });
      std::printf("%-22s %-12s %4d %9zu %9.1f %9.2f %9.2f %7zu\n", "login", kdf_name.c_str(), n,
                  login.requests, login.requests / login.seconds, login.p50_ms, login.p95_ms,
                  login.errors);
      std::fflush(stdout);
    }
    if (kdf == KdfStrength::min) {
      for (int n : {1, 4, 16}) {
        auto list = run(
            *port, n, seconds,
            [](HttpClient& c, int) {
              auto r = c.request("POST", "/api/auth/login",
                                 "{\"username\":\"researcher\",\"password\":\"bench password\"}",
                                 {{"Content-Type", "application/json"}});
              return std::string(r.ok() ? "ok" : "");
            },
            [&](HttpClient& c, int, const std::string&) {
              auto r = c.request("GET", list_path);
              const bool ok = r.ok() && r->status == 200 && r->body.size() > 1000;
              static std::atomic<bool> reported{false};
              if (!ok && !reported.exchange(true))
                std::fprintf(
                    stderr, "list sessions failed: %s\n",
                    r.ok() ? (std::to_string(r->status) + " " + r->body.substr(0, 200)).c_str()
                           : r.error().to_string().c_str());
              return ok;
            });
        std::printf("%-22s %-12s %4d %9zu %9.1f %9.2f %9.2f %7zu\n", "list sessions (100)", "-", n,
                    list.requests, list.requests / list.seconds, list.p50_ms, list.p95_ms,
                    list.errors);
        std::fflush(stdout);
      }
    }
    server.stop();
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return 0;
}
