// The load test (issue 6) and the streaming benchmark (issue 4): S bots at
// once (S = 1, 2, 4, 8, 16 by default), each watching the head camera and
// keeping its scene moving with gripper sweeps, with latency probes from
// rest. Prints per session and in total: delivered camera fps while the
// scene changes, command -> first frame whose scene version shows the
// command (p50/p95/p99), cloud updates, errors, the server's CPU and RSS
// over time (/proc/<pid>), and the ratio of delivered frames to what a
// bare render + encode loop achieves in the same run. Optionally a slow
// reader (a spectator that never reads) and a hostile client (malformed,
// oversize and flooding messages) join a run, and a soak reports RSS
// growth. Every loop is bounded in count and time.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "grasplab/bots/endpoint.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::bots {

struct LoadOptions {
  Endpoint endpoint;
  std::string researcher_username, researcher_password;
  std::vector<int> sessions = {1, 2, 4, 8, 16};  // each 1..64
  double seconds = 20;                           // per step (wall), 5..3600
  int fps = 30;                                  // requested camera fps 1..30
  int quality = 75;                              // JPEG quality 10..95
  bool slow_reader = false;                      // add a spectator that never reads to one step
  bool hostile = false;                          // add a hostile client to that step
  int extras_at = 0;        // S of the step with the extras (0: largest S <= 8)
  double soak_minutes = 0;  // > 0: a soak of soak_sessions bots, RSS growth
  int soak_sessions = 8;
  int server_pid = 0;  // process to sample in /proc (0: none)
  // Frames per second of a bare render + encode loop on `threads` threads
  // over `seconds` (provided by a caller that links the simulator; may be
  // empty: no ratio is printed).
  std::function<double(int threads, double seconds)> bare_loop;
  // Report lines of server-side figures since the last call (where the
  // response frames' time went), printed after each step (optional: needs
  // the server in this process).
  std::function<std::string()> server_note;
  std::function<void(const std::string&)> out;  // report lines as they come
  std::function<void(const std::string&)> log;  // progress (optional)
};

struct SessionFigures {
  double fps = 0;  // frames per second while the scene changed
  std::uint64_t frames = 0, clouds = 0, dropped = 0;
  double p50 = 0, p95 = 0, p99 = 0;  // ms, command -> frame
  std::size_t latency_samples = 0;
  int errors = 0;
  std::string status;  // "ok" or why the bot did not run
};

struct LoadRow {
  int sessions = 0;
  bool extras = false;
  std::vector<SessionFigures> per_session;
  double fps_min = 0, fps_mean = 0, fps_total = 0;
  double p50 = 0, p95 = 0, p99 = 0;
  std::uint64_t clouds = 0;
  int errors = 0;
  double rss_start_mb = 0, rss_peak_mb = 0, rss_end_mb = 0;
  double cpu_percent = 0;  // of one core, mean over the step
  double bare_fps = 0;     // bare render+encode loop, min(S, cores) threads
  double ratio = 0;        // fps_total / min(S * fps, bare_fps)
  std::string extras_note;
};

struct LoadReport {
  std::vector<LoadRow> rows;
  double soak_rss_start_mb = 0, soak_rss_end_mb = 0, soak_minutes = 0;
  std::vector<std::pair<double, double>> soak_rss;  // (minutes, MB)
};

// Errors: out_of_range (options), the researcher API's errors.
Result<LoadReport> run_load(const LoadOptions& options);

// Percentile p (0..1) of samples (nearest rank); 0 when empty.
double percentile(std::vector<double> samples, double p);

// /proc figures of a process: resident set (MB) and CPU seconds (user +
// system). Errors: io_error when the process is gone.
struct ProcSample {
  double rss_mb = 0;
  double cpu_s = 0;
};
Result<ProcSample> sample_process(int pid);

}  // namespace grasplab::bots
