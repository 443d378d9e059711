#include "grasplab/bots/load.hpp"
#include "grasplab/core/thread_name.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include "grasplab/bots/bot.hpp"
#include "grasplab/bots/lab_api.hpp"
#include "grasplab/bots/ws_client.hpp"
#include "json_get.hpp"

namespace grasplab::bots {

using json = nlohmann::json;
using Steady = std::chrono::steady_clock;

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double rank = std::ceil(std::clamp(p, 0.0, 1.0) * static_cast<double>(v.size()));
  const std::size_t i = static_cast<std::size_t>(std::max(1.0, rank)) - 1;
  return v[std::min(i, v.size() - 1)];
}

Result<ProcSample> sample_process(int pid) {
  if (pid <= 0) return make_error("invalid_argument", "no process", "pid");
  const std::string base = "/proc/" + std::to_string(pid);
  std::ifstream statm(base + "/statm");
  long pages = 0, resident = 0;
  if (!(statm >> pages >> resident))
    return make_error("io_error", "cannot read " + base + "/statm");
  std::ifstream stat(base + "/stat");
  std::string line;
  if (!std::getline(stat, line)) return make_error("io_error", "cannot read " + base + "/stat");
  // fields after the parenthesised command name; utime and stime are 14, 15
  const std::size_t close = line.rfind(')');
  if (close == std::string::npos) return make_error("corrupt", base + "/stat unreadable");
  std::istringstream rest(line.substr(close + 2));
  std::string field;
  double utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime = std::atof(field.c_str());
    if (i == 15) stime = std::atof(field.c_str());
  }
  const double tick = static_cast<double>(sysconf(_SC_CLK_TCK));
  ProcSample s;
  s.rss_mb = static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / 1e6;
  s.cpu_s = (utime + stime) / (tick > 0 ? tick : 100.0);
  return s;
}

namespace {

// Samples a process every `period` on its own thread.
class Sampler {
 public:
  Sampler(int pid, double period_s) : pid_(pid) {
    if (pid_ <= 0) return;
    thread_ = std::thread([this, period_s] {
      const auto t0 = Steady::now();
      while (!stop_) {
        Result<ProcSample> s = sample_process(pid_);
        if (s) {
          std::lock_guard lock(mu_);
          samples_.emplace_back(std::chrono::duration<double>(Steady::now() - t0).count(), *s);
        }
        for (int i = 0; i < static_cast<int>(period_s * 20) && !stop_; ++i)
          std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  ~Sampler() { stop(); }
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  std::vector<std::pair<double, ProcSample>> samples() {
    std::lock_guard lock(mu_);
    return samples_;
  }

 private:
  int pid_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mu_;
  std::vector<std::pair<double, ProcSample>> samples_;
};

struct Researcher {
  LabApi api;
  std::int64_t study = 0;

  explicit Researcher(const Endpoint& e) : api(e) {}

  Result<std::int64_t> make_study(const std::string& name, double session_s) {
    Result<ApiReply> r = api.call("POST", "/api/studies",
                                  {{"name", name},
                                   {"description", "grasplab loadtest"},
                                   {"session_length_s", static_cast<int>(std::ceil(session_s))},
                                   {"anonymous_allowed", true},
                                   {"status", "active"}});
    if (!r) return r.error();
    return jint(jget(r->body, "study"), "id");
  }
  Status ensure_environments(int n) {
    Result<ApiReply> envs = api.call("GET", "/api/environments");
    if (!envs) return envs.error();
    int have = static_cast<int>(jget(envs->body, "environments").size());
    const auto tag = std::to_string(Steady::now().time_since_epoch().count() % 1'000'000);
    for (int i = have; i < n; ++i) {
      Result<ApiReply> e = api.call("POST", "/api/environments",
                                    {{"name", "load-" + tag + "-" + std::to_string(i + 1)},
                                     {"object_set", "default"},
                                     {"seed", static_cast<std::int64_t>(i + 1)}});
      if (!e) return e.error();
    }
    return ok_status();
  }
  Result<std::vector<std::string>> links(std::int64_t study_id, int n) {
    Result<ApiReply> r =
        api.call("POST", "/api/studies/" + std::to_string(study_id) + "/links", {{"count", n}});
    if (!r) return r.error();
    std::vector<std::string> out;
    for (const json& l : jget(r->body, "links")) out.push_back(jstr(l, "token"));
    return out;
  }
  // An active session of the study (for the spectator), bounded wait.
  std::int64_t active_session(std::int64_t study_id, double timeout_s) {
    const auto until = Steady::now() + wall_seconds(timeout_s);
    while (Steady::now() < until) {
      Result<ApiReply> r =
          api.call("GET", "/api/studies/" + std::to_string(study_id) + "/sessions?limit=1000");
      if (r)
        for (const json& s : jget(r->body, "sessions"))
          if (jget(s, "ended_at_ms").is_null() && jstr(s, "status", "active") == "active")
            return jint(s, "id");
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    return 0;
  }
};

struct HostileStats {
  int sent = 0, replies = 0, errors_replied = 0, rate_limited = 0, reconnects = 0;
  int closes_by_server = 0;
  std::string last_close;
  std::string status = "ok";
};

// A client that misbehaves on purpose for `seconds`: malformed JSON,
// unknown types, out-of-range and wrong-typed fields, a text message over
// the 16 KiB limit, a binary message, floods beyond the rate limit, and
// now and then a message over the server's hard size limit (the server
// closes; the client reconnects, at most 20 times).
void run_hostile(const Endpoint& ep, const std::string& token, double seconds,
                 const std::atomic<bool>& stop, HostileStats& st) {
  LabApi api(ep);
  Result<std::int64_t> study = api.enter_link(token);
  if (!study) {
    st.status = study.error().to_string();
    return;
  }
  Result<EnteredSession> s = api.join_study(*study, 60, 0.3, &stop);
  if (!s) {
    st.status = s.error().to_string();
    return;
  }
  const auto until = Steady::now() + wall_seconds(seconds);
  const std::string big(20 * 1024, 'x');
  const std::string huge(4u * 1024 * 1024, 'y');
  for (int connection = 0; connection < 21 && Steady::now() < until && !stop; ++connection) {
    WsOptions wo;
    wo.endpoint = ep;
    wo.cookie = api.cookie_header();
    Result<std::unique_ptr<WsClient>> ws = WsClient::connect(wo);
    if (!ws) {
      st.status = ws.error().to_string();
      return;
    }
    if (connection > 0) ++st.reconnects;
    WsClient& c = **ws;
    auto drain = [&] {
      for (int i = 0; i < 10'000; ++i) {
        std::optional<WsMessage> m = c.next(0);
        if (!m) break;
        if (m->binary) continue;
        json j = json::parse(m->text, nullptr, false);
        const std::string type = jstr(j, "type");
        if (type == "ack" || type == "error") ++st.replies;
        if (type == "error") {
          ++st.errors_replied;
          if (jstr(j, "code") == "rate_limited") ++st.rate_limited;
        }
      }
    };
    for (int round = 0; round < 100'000 && c.is_open() && Steady::now() < until && !stop; ++round) {
      const std::vector<std::string> bad = {
          "{not json",
          R"({"type":"teleport","id":1})",
          R"({"type":"head","id":2,"pan_steps":99,"tilt_steps":0})",
          R"({"type":"head","id":3,"pan_steps":"left","tilt_steps":0})",
          R"({"type":"set_gripper_target","id":4,"arm":"left","position":{"x":1e308,"y":0,"z":1},"orientation":{"w":1,"x":0,"y":0,"z":0}})",
          R"({"type":"set_gripper_target","id":5,"arm":"left","position":{"x":9,"y":0,"z":1},"orientation":{"w":0,"x":0,"y":0,"z":0}})",
          R"({"type":"label","id":6,"text":"before any pickup"})",
          R"({"type":"gripper","id":7,"arm":"third","action":"close"})",
          R"([1,2,3])",
          R"({"type":"heartbeat","id":-5})",
          R"({"type":"heartbeat","id":8,"extra":true})",
          "{\"type\":\"select_camera\",\"id\":9,\"camera\":\"head\",\"fps\":1000}",
      };
      for (const std::string& m : bad) {
        if (c.send_text(m)) ++st.sent;
      }
      if (c.send_text("{\"type\":\"heartbeat\",\"id\":10,\"pad\":\"" + big + "\"}")) ++st.sent;
      if (c.send_binary(std::vector<std::uint8_t>(64, 0xAB))) ++st.sent;
      // a flood: 300 commands at once, far beyond 60/s with bursts of 120
      for (int i = 0; i < 300; ++i)
        if (c.send_text("{\"type\":\"heartbeat\",\"id\":" + std::to_string(100 + i) + "}"))
          ++st.sent;
      // every 5th round, a message over any sane limit
      if (round % 5 == 4 &&
          c.send_text("{\"type\":\"heartbeat\",\"id\":11,\"pad\":\"" + huge + "\"}"))
        ++st.sent;
      const auto pause_until = Steady::now() + std::chrono::milliseconds(500);
      while (Steady::now() < pause_until && c.is_open()) {
        drain();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    }
    drain();
    if (!c.is_open()) {
      ++st.closes_by_server;
      st.last_close = std::to_string(c.close_code()) + " " + c.close_reason();
    }
  }
}

SessionFigures figures_of(const BotReport& r) {
  SessionFigures f;
  f.status = r.status ? "ok" : r.status.error().to_string();
  const BotCounters& c = r.counters;
  f.frames = c.frames;
  f.clouds = c.clouds;
  f.dropped = c.frames_dropped;
  f.fps = c.moving_seconds > 0 ? static_cast<double>(c.moving_frames) / c.moving_seconds : 0;
  f.p50 = percentile(c.latency_ms, 0.5);
  f.p95 = percentile(c.latency_ms, 0.95);
  f.p99 = percentile(c.latency_ms, 0.99);
  f.latency_samples = c.latency_ms.size();
  f.errors = c.protocol_errors + (r.status ? 0 : 1);
  return f;
}

}  // namespace

Result<LoadReport> run_load(const LoadOptions& opt) {
  for (int s : opt.sessions)
    if (s < 1 || s > 64)
      return make_error("out_of_range", "sessions must be 1..64 each", "sessions");
  if (opt.sessions.empty() && opt.soak_minutes <= 0)
    return make_error("invalid_argument", "nothing to run", "sessions");
  if (opt.seconds < 5 || opt.seconds > 3600)
    return make_error("out_of_range", "seconds per step must be 5..3600", "seconds");
  if (opt.fps < 1 || opt.fps > 30) return make_error("out_of_range", "fps must be 1..30", "fps");
  if (opt.soak_minutes < 0 || opt.soak_minutes > 24 * 60)
    return make_error("out_of_range", "soak minutes must be 0..1440", "soak_minutes");
  auto out = [&](const std::string& s) {
    if (opt.out) opt.out(s);
  };
  auto log = [&](const std::string& s) {
    if (opt.log) opt.log(s);
  };
  Researcher res(opt.endpoint);
  if (Status s = res.api.login(opt.researcher_username, opt.researcher_password); !s)
    return s.error();
  int extras_at = opt.extras_at;
  if (extras_at <= 0)
    for (int s : opt.sessions)
      if (s <= 8) extras_at = std::max(extras_at, s);
  const bool any_extras = opt.slow_reader || opt.hostile;
  int max_s = 0;
  for (int s : opt.sessions) max_s = std::max(max_s, s);
  if (opt.soak_minutes > 0) max_s = std::max(max_s, opt.soak_sessions);
  if (Status s = res.ensure_environments(max_s + (opt.hostile ? 1 : 0)); !s) return s.error();
  Result<std::int64_t> study = res.make_study("loadtest", opt.seconds + 60);
  if (!study) return study.error();
  const int cores = std::max(1u, std::thread::hardware_concurrency());

  LoadReport report;
  std::vector<std::pair<int, bool>> steps;
  for (int s : opt.sessions) steps.emplace_back(s, false);
  if (any_extras && extras_at > 0) steps.emplace_back(extras_at, true);

  out("S  extras  fps/session min/mean  total fps  cmd->frame p50/p95/p99 ms  clouds  errors  "
      "server RSS MB start/peak/end  CPU %  bare fps  ratio");
  for (const auto& [S, extras] : steps) {
    if (opt.server_note) (void)opt.server_note();  // what came before this step
    Result<std::vector<std::string>> tokens =
        res.links(*study, S + (extras && opt.hostile ? 1 : 0));
    if (!tokens) return tokens.error();
    LoadRow row;
    row.sessions = S;
    row.extras = extras;
    if (opt.bare_loop) row.bare_fps = opt.bare_loop(std::min(S, cores), 2.0);
    Sampler sampler(opt.server_pid, 0.5);
    std::atomic<bool> stop{false};
    std::vector<BotReport> reports(S);
    std::vector<std::thread> threads;
    for (int i = 0; i < S; ++i)
      threads.emplace_back([&, i] {
        set_thread_name("bot-" + std::to_string(i + 1));
        BotOptions b;
        b.endpoint = opt.endpoint;
        b.link_token = (*tokens)[i];
        b.mode = BotMode::kSweep;
        b.camera_fps = opt.fps;
        b.camera_quality = opt.quality;
        b.seed = static_cast<std::uint64_t>(i + 1);
        b.max_session_s = opt.seconds;
        b.max_queue_wait_s = 60;
        b.name = "load" + std::to_string(S) + "-" + std::to_string(i + 1);
        b.stop = &stop;
        reports[i] = run_bot(b);
      });
    // extras: a spectator that never reads, a hostile participant
    HostileStats hostile;
    std::thread hostile_thread;
    std::unique_ptr<WsClient> slow;
    std::string slow_note;
    if (extras && opt.slow_reader) {
      const std::int64_t watched = res.active_session(*study, 20);
      if (watched > 0) {
        WsOptions wo;
        wo.endpoint = opt.endpoint;
        wo.target = "/ws?watch=" + std::to_string(watched);
        wo.cookie = res.api.cookie_header();
        wo.read = false;
        Result<std::unique_ptr<WsClient>> w = WsClient::connect(wo);
        if (w) {
          slow = std::move(*w);
          (void)slow->send_text(
              R"({"type":"select_camera","id":1,"camera":"head","fps":30,"quality":95})");
          slow_note = "slow spectator of session " + std::to_string(watched);
        } else {
          slow_note = "slow reader could not connect: " + w.error().to_string();
        }
      } else {
        slow_note = "slow reader: no active session to watch";
      }
    }
    if (extras && opt.hostile)
      hostile_thread = std::thread(
          [&] { run_hostile(opt.endpoint, tokens->back(), opt.seconds, stop, hostile); });
    for (std::thread& t : threads) t.join();
    stop = true;
    if (hostile_thread.joinable()) hostile_thread.join();
    if (slow) {
      const bool still_open = slow->is_open();
      slow_note += still_open
                       ? " (still connected at the end)"
                       : " (closed by the server: " + std::to_string(slow->close_code()) + ")";
      slow.reset();
    }
    sampler.stop();

    // figures
    std::vector<double> all_latency;
    double fps_sum = 0;
    row.fps_min = 1e9;
    for (const BotReport& r : reports) {
      SessionFigures f = figures_of(r);
      all_latency.insert(all_latency.end(), r.counters.latency_ms.begin(),
                         r.counters.latency_ms.end());
      row.fps_min = std::min(row.fps_min, f.fps);
      fps_sum += f.fps;
      row.clouds += f.clouds;
      row.errors += f.errors;
      row.per_session.push_back(f);
    }
    if (reports.empty()) row.fps_min = 0;
    row.fps_mean = S ? fps_sum / S : 0;
    row.fps_total = fps_sum;
    row.p50 = percentile(all_latency, 0.5);
    row.p95 = percentile(all_latency, 0.95);
    row.p99 = percentile(all_latency, 0.99);
    const auto samples = sampler.samples();
    if (!samples.empty()) {
      row.rss_start_mb = samples.front().second.rss_mb;
      row.rss_end_mb = samples.back().second.rss_mb;
      for (const auto& [t, s] : samples) row.rss_peak_mb = std::max(row.rss_peak_mb, s.rss_mb);
      const double dt = samples.back().first - samples.front().first;
      if (dt > 0)
        row.cpu_percent = 100.0 * (samples.back().second.cpu_s - samples.front().second.cpu_s) / dt;
    }
    if (row.bare_fps > 0)
      row.ratio = row.fps_total / std::min(static_cast<double>(S) * opt.fps, row.bare_fps);
    if (extras) {
      if (!slow_note.empty()) row.extras_note += slow_note + "; ";
      if (opt.hostile) {
        char buf[320];
        std::snprintf(buf, sizeof buf,
                      "hostile client: %s, %d messages sent, %d replies (%d errors, %d "
                      "rate_limited), closed by the server %d times (last %s), %d reconnects; ",
                      hostile.status.c_str(), hostile.sent, hostile.replies, hostile.errors_replied,
                      hostile.rate_limited, hostile.closes_by_server, hostile.last_close.c_str(),
                      hostile.reconnects);
        row.extras_note += buf;
      }
      // did everyone else's frame rate hold? compare with the same S without extras
      for (const LoadRow& r : report.rows)
        if (r.sessions == S && !r.extras) {
          const bool held = row.fps_min >= 0.9 * r.fps_min;
          char buf[200];
          std::snprintf(buf, sizeof buf,
                        "frame rate of the other sessions %s: min %.1f fps vs %.1f without extras",
                        held ? "held" : "did NOT hold", row.fps_min, r.fps_min);
          row.extras_note += buf;
        }
    }
    char line[400];
    std::snprintf(line, sizeof line,
                  "%-2d %-6s  %6.1f / %-6.1f      %7.1f    %6.1f / %6.1f / %6.1f       %6llu  %6d  "
                  "%7.0f / %7.0f / %7.0f  %5.0f  %8.1f  %5.2f",
                  S, extras ? "yes" : "no", row.fps_min, row.fps_mean, row.fps_total, row.p50,
                  row.p95, row.p99, static_cast<unsigned long long>(row.clouds), row.errors,
                  row.rss_start_mb, row.rss_peak_mb, row.rss_end_mb, row.cpu_percent, row.bare_fps,
                  row.ratio);
    out(line);
    for (std::size_t i = 0; i < row.per_session.size(); ++i) {
      const SessionFigures& f = row.per_session[i];
      std::snprintf(line, sizeof line,
                    "     session %2zu: %5.1f fps, %6llu frames (%llu dropped by the client), %llu "
                    "clouds, latency p50/p95/p99 %.1f/%.1f/%.1f ms (%zu probes), %d errors%s%s",
                    i + 1, f.fps, static_cast<unsigned long long>(f.frames),
                    static_cast<unsigned long long>(f.dropped),
                    static_cast<unsigned long long>(f.clouds), f.p50, f.p95, f.p99,
                    f.latency_samples, f.errors, f.status == "ok" ? "" : ", ",
                    f.status == "ok" ? "" : f.status.c_str());
      out(line);
    }
    if (!row.extras_note.empty()) out("     extras: " + row.extras_note);
    if (opt.server_note) {
      const std::string note = opt.server_note();
      if (!note.empty()) out(note);
    }
    if (samples.size() > 2) {
      std::string series = "     server RSS MB / CPU % over time:";
      for (std::size_t i = 1; i < samples.size();
           i += std::max<std::size_t>(1, samples.size() / 8)) {
        const double dt = samples[i].first - samples[i - 1].first;
        const double cpu =
            dt > 0 ? 100.0 * (samples[i].second.cpu_s - samples[i - 1].second.cpu_s) / dt : 0;
        std::snprintf(line, sizeof line, " t=%.0fs %.0f/%.0f%%", samples[i].first,
                      samples[i].second.rss_mb, cpu);
        series += line;
      }
      out(series);
    }
    report.rows.push_back(std::move(row));
    log("step S=" + std::to_string(S) + " done");
  }

  if (opt.soak_minutes > 0) {
    Result<std::int64_t> soak_study = res.make_study("loadtest soak", opt.soak_minutes * 60 + 60);
    if (!soak_study) return soak_study.error();
    Result<std::vector<std::string>> tokens = res.links(*soak_study, opt.soak_sessions);
    if (!tokens) return tokens.error();
    Sampler sampler(opt.server_pid, 10.0);
    std::atomic<bool> stop{false};
    std::vector<BotReport> reports(opt.soak_sessions);
    std::vector<std::thread> threads;
    for (int i = 0; i < opt.soak_sessions; ++i)
      threads.emplace_back([&, i] {
        BotOptions b;
        b.endpoint = opt.endpoint;
        b.link_token = (*tokens)[i];
        // the soak runs the participants' task loop: grasps, labels, placements
        b.mode = BotMode::kTasks;
        b.profile = static_cast<Profile>(i % 3);
        b.camera_fps = opt.fps;
        b.seed = 1000 + static_cast<std::uint64_t>(i);
        b.max_session_s = opt.soak_minutes * 60;
        b.max_queue_wait_s = 60;
        b.stop = &stop;
        reports[i] = run_bot(b);
      });
    for (std::thread& t : threads) t.join();
    sampler.stop();
    const auto samples = sampler.samples();
    report.soak_minutes = opt.soak_minutes;
    for (const auto& [t, s] : samples) report.soak_rss.emplace_back(t / 60.0, s.rss_mb);
    if (!samples.empty()) {
      report.soak_rss_start_mb = samples.front().second.rss_mb;
      report.soak_rss_end_mb = samples.back().second.rss_mb;
    }
    int pickups = 0, errors = 0;
    std::uint64_t frames = 0;
    for (const BotReport& r : reports) {
      pickups += r.counters.pickups_ok;
      errors += r.counters.protocol_errors + (r.status ? 0 : 1);
      frames += r.counters.frames;
    }
    char line[300];
    std::snprintf(line, sizeof line,
                  "soak: %d bots for %.1f min: RSS %.0f MB -> %.0f MB (growth %+.0f MB), %d "
                  "pickups, %llu frames, %d errors",
                  opt.soak_sessions, opt.soak_minutes, report.soak_rss_start_mb,
                  report.soak_rss_end_mb, report.soak_rss_end_mb - report.soak_rss_start_mb,
                  pickups, static_cast<unsigned long long>(frames), errors);
    out(line);
    std::string series = "soak RSS MB by minute:";
    for (const auto& [m, mb] : report.soak_rss) {
      std::snprintf(line, sizeof line, " %.1f:%.0f", m, mb);
      series += line;
    }
    out(series);
  }
  return report;
}

}  // namespace grasplab::bots
