// LabServer: the whole grasplab server in one object — App (HTTP API,
// accounts, studies), HttpServer (Beast, loopback by default) and the
// LiveLab behind /ws — started on an ephemeral port. For tests, benchmarks,
// bots and crowd runs that want a real server in-process; `grasplab serve`
// composes the same parts from its flags.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "grasplab/core/clock.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/lab/live_lab.hpp"
#include "grasplab/server/security.hpp"

namespace grasplab::server {
class App;
}

namespace grasplab::lab {

struct LabServerOptions {
  std::string db_path;                // SQLite file (created and migrated when missing)
  std::string web_root;               // static files; empty = none
  std::string address = "127.0.0.1";  // bind address
  std::uint16_t port = 0;             // 0 = ephemeral
  const Clock* clock = nullptr;       // App and live lab; null = system clock
  double sim_speed = 1.0;             // simulated s per wall s (0 .. 50; 0 = unthrottled)
  bool manual_stepping = false;       // physics only through the workers' advance() (tests)
  int io_threads = 2;
  int handler_threads = 4;
  server::KdfStrength kdf = server::KdfStrength::min;  // cheap hashing for tests and bots
  bool db_sync_full = false;  // true = fsync every commit (as `serve` does)
  std::int64_t time_remaining_interval_ms = 30'000;
  int max_spectators = 8;
  // Server log lines (requests, live lab). Null = discarded.
  std::function<void(const std::string&)> log;
};

class LabServer {
 public:
  static Result<std::unique_ptr<LabServer>> start(LabServerOptions options);
  ~LabServer();  // stop()
  LabServer(const LabServer&) = delete;
  LabServer& operator=(const LabServer&) = delete;

  std::uint16_t port() const;
  std::string base_url() const;  // "http://127.0.0.1:<port>"
  server::App& app();
  LiveLab& live();
  // Stops the live lab (ends sessions, closes its WebSockets, joins the
  // workers), then HTTP, whose io_context the connections used. Idempotent.
  void stop();

  struct Impl;

 private:
  explicit LabServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace grasplab::lab
