// LiveLab: the live part of `grasplab serve`. It runs one EnvironmentWorker
// per environment of the database (each on its own thread, owning its
// simulated scene), binds participant sessions to them, and answers the
// `/ws` WebSocket endpoint (docs/protocol.md §0).
//
// Who may connect (decided at the upgrade, on an HTTP handler thread):
//   - a participant with an active session (entered over HTTP inside their
//     slot or after a queue hand-off): `/ws` or `/ws?session=<id>`; the
//     session is bound to its environment's worker (begin_session) on first
//     connect; a later connection of the same participant takes over
//     (the older one is closed with 4001) — reconnection inside the slot;
//   - a researcher or admin watching read-only: `/ws?watch=<session id>` or
//     `/ws?environment=<id>` (at most max_spectators per environment).
// Refusals: unauthenticated 401, bad_origin/forbidden 403, not_found 404,
// session_ended / conflict (the environment is bound to another
// participant) 409, busy 503.
//
// Ends: the worker ends the session at its deadline (slot end or session
// length), the participant finishing, or a researcher ending it over HTTP
// (the App calls the ender hook); either way the App stores the end with
// the completion code the participant was shown, frees the environment and
// hands it to the queue; the scene is saved and self-reset by the worker.
//
// Threading: the lab's own state is under one mutex; database reads use the
// lab's own connection (under its own mutex), writes go through one
// DbWriter shared by the workers; work that must not run on a worker
// thread (App calls after a worker-side end) runs on the lab's control
// thread.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/clock.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/live/stream_control.hpp"
#include "grasplab/server/websocket.hpp"

namespace grasplab::server {
class App;
class HttpServer;
}  // namespace grasplab::server

namespace grasplab::live {
class EnvironmentWorker;
struct WorkerSnapshot;
struct ResponseTiming;
}  // namespace grasplab::live

namespace grasplab::lab {

struct LiveLabOptions {
  std::string db_path;  // the App's database (the lab opens its own connections)
  // Simulated seconds per wall second: 1 = real time; > 1 faster (tests,
  // crowd runs); 0 = as fast as the CPU allows. Range 0 .. 50.
  double sim_speed = 1.0;
  // Tests that assert a physical outcome: the workers step physics only
  // through EnvironmentWorker::advance() (sim_speed is then ignored).
  bool manual_stepping = false;
  const Clock* clock = nullptr;    // the App's clock (slot ends, idle timers); null = system
  int max_spectators = 8;          // per environment, 0 .. 64
  bool start_all = true;           // start every environment's worker at start (else on first use)
  std::size_t command_queue = 64;  // per worker, 1 .. 4096
  std::int64_t time_remaining_interval_ms = 30'000;  // time_remaining events, >= 1000
  bool db_sync_full = true;                          // fsync every commit of the lab's writer
  // Adapt each participant's camera stream (JPEG quality, frame rate) to
  // their connection within these limits (live/stream_control.hpp,
  // docs/protocol.md "Stream adaptation"); false = fixed as requested.
  bool stream_adapt = true;
  live::StreamLimits stream_limits;
  std::function<void(const std::string&)> log;  // null = stderr
};

struct EnvironmentLiveStatus {
  std::int64_t environment_id = 0;
  bool running = false;                    // its worker thread is up
  std::optional<std::int64_t> session_id;  // bound participant session
  bool participant_connected = false;
  int spectators = 0;
  std::uint64_t frames_rendered = 0;
  double sim_time = 0;
};

class LiveLab {
 public:
  // Opens the lab's database connections and (start_all) the workers of
  // every environment; one that cannot start (unknown object set ...) is
  // logged and left off (connecting to it gives its error). Errors:
  // invalid_argument (option named), storage errors.
  static Result<std::unique_ptr<LiveLab>> start(server::App& app, LiveLabOptions options);
  ~LiveLab();  // stop()
  LiveLab(const LiveLab&) = delete;
  LiveLab& operator=(const LiveLab&) = delete;

  // The `/ws` endpoint for HttpServer::set_websocket_endpoint.
  server::WsEndpoint endpoint();

  // The worker of an environment, started on first use. Errors: not_found,
  // invalid_argument (unknown object set), simulator errors.
  Result<live::EnvironmentWorker*> worker(std::int64_t environment_id);
  std::vector<EnvironmentLiveStatus> status() const;

  // Every running worker's response timings since the last call.
  std::vector<live::ResponseTiming> take_response_timings();

  // Ends bound sessions (status "aborted" is not used: they end as
  // "server_stopped" and are completed by the App), stops the workers,
  // flushes the writer. Idempotent.
  void stop();

  struct Impl;

 private:
  explicit LiveLab(std::shared_ptr<Impl> impl);
  std::shared_ptr<Impl> impl_;
};

// Starts a LiveLab for `app` and routes `/ws` of `server` to it (call
// before server.start()). The returned handle keeps the lab alive; destroy
// it after server.stop().
Result<std::shared_ptr<LiveLab>> attach_live_lab(server::App& app, server::HttpServer& server,
                                                 LiveLabOptions options);

}  // namespace grasplab::lab
