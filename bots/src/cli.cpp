#include "grasplab/bots/cli.hpp"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "grasplab/bots/bot.hpp"
#include "grasplab/bots/crowd.hpp"
#include "grasplab/bots/lab_api.hpp"
#include "grasplab/bots/load.hpp"
#include "grasplab/bots/render_baseline.hpp"
#ifdef GRASPLAB_BOTS_WITH_LAB
#include "grasplab/bots/lab_host.hpp"
#endif
#include "json_get.hpp"

namespace grasplab::bots {

namespace {

std::mutex g_print_mu;
void print_line(const std::string& s) {
  std::lock_guard lock(g_print_mu);
  std::printf("%s\n", s.c_str());
  std::fflush(stdout);
}
void log_line(const std::string& s) {
  std::lock_guard lock(g_print_mu);
  std::fprintf(stderr, "%s\n", s.c_str());
}

// Flags: "--name value" or "--name" (boolean). Unknown flags are errors.
struct Args {
  std::map<std::string, std::vector<std::string>> values;
  std::string error;

  Args(int argc, char** argv, const std::vector<std::string>& with_value,
       const std::vector<std::string>& booleans) {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      bool known = false;
      for (const std::string& b : booleans)
        if (a == b) {
          values[a].push_back("1");
          known = true;
        }
      for (const std::string& v : with_value)
        if (a == v) {
          if (i + 1 >= argc) {
            error = a + " needs a value";
            return;
          }
          values[a].push_back(argv[++i]);
          known = true;
        }
      if (!known) {
        error = "unknown option '" + a + "'";
        return;
      }
    }
  }
  bool has(const std::string& k) const { return values.count(k) > 0; }
  std::string str(const std::string& k, const std::string& def = {}) const {
    auto it = values.find(k);
    return it == values.end() ? def : it->second.back();
  }
  // Number in [lo, hi]; sets error otherwise.
  double num(const std::string& k, double def, double lo, double hi) {
    if (!has(k)) return def;
    char* end = nullptr;
    const std::string s = str(k);
    const double v = std::strtod(s.c_str(), &end);
    if (s.empty() || *end != '\0' || !(v >= lo && v <= hi)) {
      error = k + " must be a number in " + std::to_string(lo) + ".." + std::to_string(hi);
      return def;
    }
    return v;
  }
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep))
    if (!item.empty()) out.push_back(item);
  return out;
}

// A password from a file (first line) or an environment variable.
std::string password_from(const Args& a, const std::string& file_flag, const char* env) {
  if (a.has(file_flag)) {
    std::ifstream f(a.str(file_flag));
    std::string line;
    std::getline(f, line);
    return line;
  }
  const char* v = std::getenv(env);
  return v ? v : "";
}

int usage_error(const char* cmd, const std::string& what) {
  std::fprintf(stderr, "grasplab %s: %s (see 'grasplab %s --help')\n", cmd, what.c_str(), cmd);
  return 2;
}

std::string bot_line(const BotReport& r) {
  char buf[600];
  const BotCounters& c = r.counters;
  if (!r.status) {
    std::snprintf(buf, sizeof buf, "%-8s %-7s could not take part: %s", r.name.c_str(),
                  std::string(to_string(r.profile)).c_str(), r.status.error().to_string().c_str());
    return buf;
  }
  std::snprintf(
      buf, sizeof buf,
      "%-8s %-7s session %lld (%s): pickups %d ok / %d failed (%d attempts, %d "
      "unreachable), placements %d ok / %d failed, labels %d (%d mistaken), score %lld, "
      "%llu frames, %llu clouds, latency p50/p95 %.0f/%.0f ms, %d protocol errors, "
      "%.0f s, end: %s",
      r.name.c_str(), std::string(to_string(r.profile)).c_str(),
      static_cast<long long>(r.session_id), r.feedback.c_str(), c.pickups_ok, c.pickups_failed,
      c.attempts, c.unreachable, c.placements_ok, c.placements_failed, c.labels, c.labels_mistaken,
      static_cast<long long>(c.score), static_cast<unsigned long long>(c.frames),
      static_cast<unsigned long long>(c.clouds), percentile(c.latency_ms, 0.5),
      percentile(c.latency_ms, 0.95), c.protocol_errors, c.session_seconds, c.end_reason.c_str());
  std::string s = buf;
  for (const std::string& e : c.error_samples) s += "\n           error: " + e;
  return s;
}

const char* kBotHelp =
    "usage: grasplab bot --url http://127.0.0.1:PORT <who> [options]\n"
    "Scripted participants that use only the public HTTP API and /ws.\n"
    "who (one of):\n"
    "  --link TOKEN            a one-time participant link (repeat for more bots)\n"
    "  --links-file FILE       one link token per line\n"
    "  --user NAME --study ID  log in as a participant (password: GRASPLAB_PASSWORD\n"
    "                          or --password-file FILE); one bot\n"
    "  --researcher NAME --study ID --count N\n"
    "                          create N links on the study as a researcher (password:\n"
    "                          GRASPLAB_RESEARCHER_PASSWORD or --researcher-password-file)\n"
    "options:\n"
    "  --count N               bots (1..256, default: one per link)\n"
    "  --minutes M             leave the session after M minutes (default 30)\n"
    "  --profile P             expert | average | novice (default average)\n"
    "  --label-errors R        label mistake rate 0..1 (default: the profile's)\n"
    "  --seed S                random seed (default 1)\n"
    "  --fps F                 head camera fps 1..30 (default 15)\n"
    "  --quiet                 no progress lines on stderr\n"
    "  --verbose               every step of every bot on stderr\n"
    "Only loopback addresses are accepted.\n";

}  // namespace

int bot_main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kBotHelp);
      return 0;
    }
  Args a(argc, argv,
         {"--url", "--link", "--links-file", "--user", "--study", "--researcher", "--count",
          "--minutes", "--profile", "--label-errors", "--seed", "--fps", "--password-file",
          "--researcher-password-file"},
         {"--quiet", "--verbose"});
  if (!a.error.empty()) return usage_error("bot", a.error);
  Result<Endpoint> ep = parse_loopback_url(a.str("--url"));
  if (!ep) return usage_error("bot", ep.error().to_string());
  Result<Profile> profile = parse_profile(a.str("--profile", "average"));
  if (!profile) return usage_error("bot", profile.error().to_string());
  const double minutes = a.num("--minutes", 30, 0.05, 24 * 60);
  const double label_errors = a.num("--label-errors", -1, -1, 1);
  const double seed = a.num("--seed", 1, 0, 9e15);
  const double fps = a.num("--fps", 15, 1, 30);
  const double study = a.num("--study", 0, 0, 9e15);
  double count = a.num("--count", 0, 1, 256);
  if (!a.error.empty()) return usage_error("bot", a.error);

  std::vector<std::string> tokens;
  if (a.has("--link")) tokens = a.values["--link"];
  if (a.has("--links-file")) {
    std::ifstream f(a.str("--links-file"));
    if (!f) return usage_error("bot", "cannot read " + a.str("--links-file"));
    std::string line;
    for (int i = 0; i < 10'000 && std::getline(f, line); ++i)
      if (!line.empty()) tokens.push_back(line);
  }
  if (a.has("--researcher")) {
    if (study <= 0) return usage_error("bot", "--researcher needs --study ID");
    LabApi r(*ep);
    if (Status s = r.login(a.str("--researcher"), password_from(a, "--researcher-password-file",
                                                                "GRASPLAB_RESEARCHER_PASSWORD"));
        !s) {
      std::fprintf(stderr, "grasplab bot: %s\n", s.error().to_string().c_str());
      return 1;
    }
    const int n = count > 0 ? static_cast<int>(count) : 1;
    Result<ApiReply> links = r.call(
        "POST", "/api/studies/" + std::to_string(std::int64_t(study)) + "/links", {{"count", n}});
    if (!links) {
      std::fprintf(stderr, "grasplab bot: %s\n", links.error().to_string().c_str());
      return 1;
    }
    for (const auto& l : jget(links->body, "links")) tokens.push_back(jstr(l, "token"));
  }
  const bool by_login = a.has("--user");
  if (tokens.empty() && !by_login)
    return usage_error("bot", "give --link, --links-file, --researcher or --user");
  if (by_login && study <= 0) return usage_error("bot", "--user needs --study ID");
  const int bots = by_login ? 1
                            : static_cast<int>(count > 0 ? std::min<double>(count, tokens.size())
                                                         : tokens.size());
  std::vector<BotReport> reports(bots);
  std::vector<std::thread> threads;
  const bool quiet = a.has("--quiet");
  for (int i = 0; i < bots; ++i)
    threads.emplace_back([&, i] {
      BotOptions o;
      o.endpoint = *ep;
      if (by_login) {
        o.username = a.str("--user");
        o.password = password_from(a, "--password-file", "GRASPLAB_PASSWORD");
        o.study_id = static_cast<std::int64_t>(study);
      } else {
        o.link_token = tokens[i];
      }
      o.profile = *profile;
      o.label_error_rate = label_errors;
      o.seed = static_cast<std::uint64_t>(seed) * 1000 + i;
      o.camera_fps = static_cast<int>(fps);
      o.max_session_s = minutes * 60;
      o.max_queue_wait_s = minutes * 60;
      o.name = "bot" + std::to_string(i + 1);
      if (!quiet) o.log = log_line;
      o.verbose = a.has("--verbose");
      reports[i] = run_bot(o);
    });
  for (std::thread& t : threads) t.join();
  int failed = 0, ok = 0, pickups = 0;
  for (const BotReport& r : reports) {
    print_line(bot_line(r));
    if (!r.status) ++failed;
    ok += r.counters.pickups_ok;
    pickups += r.counters.pickups_ok + r.counters.pickups_failed;
  }
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "total: %d bots, %d could not take part, pickups %d of %d (%.1f%%)", bots, failed,
                ok, pickups, pickups ? 100.0 * ok / pickups : 0.0);
  print_line(buf);
  return failed == bots ? 1 : 0;
}

namespace {

const char* kCrowdHelp =
    "usage: grasplab crowd (--url http://127.0.0.1:PORT --researcher NAME | --db FILE) [options]\n"
    "A whole simulated user study through the server: a study that allows anonymous\n"
    "participants, one-time links, P bots (walk-in queue, balanced conditions).\n"
    "  --url URL --researcher NAME   a running server; password GRASPLAB_RESEARCHER_PASSWORD\n"
    "                                or --researcher-password-file FILE\n"
    "  --db FILE                     start a server in this process on FILE (created when\n"
    "                                missing); --sim-speed X (simulated s per wall s, 1)\n"
    "  --study ID                    an existing study (default: create one)\n"
    "  --participants P              bots (1..1000, default 6)\n"
    "  --per-condition K             K bots per condition (P = K x 3 default conditions)\n"
    "  --session-seconds S           session length of a new study (60..86400, 300)\n"
    "  --environments E              create environments until there are E (default 3)\n"
    "  --concurrency C               bots at once (default: number of environments)\n"
    "  --profiles a,b,c              profiles, balanced within each condition\n"
    "                                (default expert,average,novice)\n"
    "  --label-errors R              label mistake rate 0..1 for every bot\n"
    "  --seed S, --fps F, --minutes M (bound of the whole run, default 120), --quiet,\n"
    "  --verbose (every step of every bot)\n";

}  // namespace

int crowd_main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kCrowdHelp);
      return 0;
    }
  Args a(argc, argv,
         {"--url", "--researcher", "--researcher-password-file", "--db", "--sim-speed", "--study",
          "--participants", "--per-condition", "--session-seconds", "--environments",
          "--concurrency", "--profiles", "--label-errors", "--seed", "--fps", "--minutes"},
         {"--quiet", "--verbose"});
  if (!a.error.empty()) return usage_error("crowd", a.error);
  CrowdOptions o;
  o.study_id = static_cast<std::int64_t>(a.num("--study", 0, 0, 9e15));
  o.participants = static_cast<int>(a.num("--participants", 6, 1, 1000));
  if (a.has("--per-condition"))
    o.participants = 3 * static_cast<int>(a.num("--per-condition", 2, 1, 333));
  o.session_length_s = a.num("--session-seconds", 300, 60, 86400);
  o.environments = static_cast<int>(a.num("--environments", 3, 0, 64));
  o.concurrency = static_cast<int>(a.num("--concurrency", 0, 0, 256));
  o.label_error_rate = a.num("--label-errors", -1, -1, 1);
  o.seed = static_cast<std::uint64_t>(a.num("--seed", 1, 0, 9e15));
  o.camera_fps = static_cast<int>(a.num("--fps", 15, 1, 30));
  o.max_minutes = a.num("--minutes", 120, 0.5, 7 * 24 * 60);
  const double speed = a.num("--sim-speed", 1, 0, 50);
  if (!a.error.empty()) return usage_error("crowd", a.error);
  if (a.has("--profiles")) {
    o.profiles.clear();
    for (const std::string& p : split(a.str("--profiles"), ',')) {
      Result<Profile> pr = parse_profile(p);
      if (!pr) return usage_error("crowd", pr.error().to_string());
      o.profiles.push_back(*pr);
    }
    if (o.profiles.empty()) return usage_error("crowd", "--profiles is empty");
  }
  if (!a.has("--quiet")) o.log = log_line;
  o.verbose = a.has("--verbose");
#ifdef GRASPLAB_BOTS_WITH_LAB
  std::unique_ptr<LabHost> host;
#endif
  if (a.has("--db")) {
#ifdef GRASPLAB_BOTS_WITH_LAB
    LabHostOptions ho;
    ho.db_path = a.str("--db");
    ho.sim_speed = speed;
    ho.db_sync_full = true;
    Result<std::unique_ptr<LabHost>> h = LabHost::start(ho);
    if (!h) {
      std::fprintf(stderr, "grasplab crowd: %s\n", h.error().to_string().c_str());
      return 1;
    }
    host = std::move(*h);
    o.endpoint = host->endpoint();
    o.researcher_username = host->researcher_username();
    o.researcher_password = host->researcher_password();
    print_line("server in this process on " + o.endpoint.origin() + ", database " + ho.db_path);
#else
    (void)speed;
    return usage_error("crowd", "--db needs a build with the live lab (server/lab)");
#endif
  } else {
    Result<Endpoint> ep = parse_loopback_url(a.str("--url"));
    if (!ep) return usage_error("crowd", ep.error().to_string());
    if (!a.has("--researcher")) return usage_error("crowd", "--url needs --researcher NAME");
    o.endpoint = *ep;
    o.researcher_username = a.str("--researcher");
    o.researcher_password =
        password_from(a, "--researcher-password-file", "GRASPLAB_RESEARCHER_PASSWORD");
  }
  Result<CrowdReport> r = run_crowd(o);
  if (!r) {
    std::fprintf(stderr, "grasplab crowd: %s\n", r.error().to_string().c_str());
    return 1;
  }
  for (const BotReport& b : r->bots) print_line(bot_line(b));
  print_line(r->text());
  return 0;
}

namespace {

const char* kLoadHelp =
    "usage: grasplab loadtest [options]\n"
    "Concurrent bots watching the head camera while their scenes move; prints per session\n"
    "and in total: fps, command->frame latency p50/p95/p99, clouds, errors, server CPU and\n"
    "RSS, and the ratio to a bare render+encode loop measured in the same run.\n"
    "  (default)                     a server in this process on a fresh temp database\n"
    "  --db FILE                     ... on this database; --sim-speed X (default 1)\n"
    "  --url URL --researcher NAME   a running server (password GRASPLAB_RESEARCHER_PASSWORD\n"
    "                                or --researcher-password-file); --server-pid PID for\n"
    "                                its CPU and RSS\n"
    "  --sessions 1,2,4,8,16         the steps (each 1..64)\n"
    "  --seconds 20                  per step (5..3600)\n"
    "  --fps 30 --quality 75         what each bot asks the head camera for\n"
    "  --slow-reader                 add a spectator that never reads to one step\n"
    "  --hostile                     add a client sending malformed, oversize and flooding\n"
    "                                messages to that step\n"
    "  --extras-at S                 the step for the extras (default: largest S <= 8)\n"
    "  --soak-minutes M              then a soak of --soak-sessions N bots (default 8)\n"
    "  --no-baseline                 skip the bare render+encode loop\n";

}  // namespace

int loadtest_main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kLoadHelp);
      return 0;
    }
  Args a(argc, argv,
         {"--url", "--researcher", "--researcher-password-file", "--server-pid", "--db",
          "--sim-speed", "--sessions", "--seconds", "--fps", "--quality", "--extras-at",
          "--soak-minutes", "--soak-sessions"},
         {"--slow-reader", "--hostile", "--no-baseline", "--quiet"});
  if (!a.error.empty()) return usage_error("loadtest", a.error);
  LoadOptions o;
  if (a.has("--sessions")) {
    o.sessions.clear();
    for (const std::string& s : split(a.str("--sessions"), ',')) {
      char* end = nullptr;
      const long v = std::strtol(s.c_str(), &end, 10);
      if (*end != '\0' || v < 1 || v > 64) return usage_error("loadtest", "--sessions: 1..64 each");
      o.sessions.push_back(static_cast<int>(v));
    }
  }
  o.seconds = a.num("--seconds", 20, 5, 3600);
  o.fps = static_cast<int>(a.num("--fps", 30, 1, 30));
  o.quality = static_cast<int>(a.num("--quality", 75, 10, 95));
  o.extras_at = static_cast<int>(a.num("--extras-at", 0, 0, 64));
  o.soak_minutes = a.num("--soak-minutes", 0, 0, 24 * 60);
  o.soak_sessions = static_cast<int>(a.num("--soak-sessions", 8, 1, 64));
  o.server_pid = static_cast<int>(a.num("--server-pid", 0, 0, 1e9));
  const double speed = a.num("--sim-speed", 1, 0, 50);
  if (!a.error.empty()) return usage_error("loadtest", a.error);
  o.slow_reader = a.has("--slow-reader");
  o.hostile = a.has("--hostile");
  o.out = print_line;
  if (!a.has("--quiet")) o.log = log_line;
#ifdef GRASPLAB_BOTS_WITH_LAB
  std::unique_ptr<LabHost> host;
#endif
  if (a.has("--url")) {
    Result<Endpoint> ep = parse_loopback_url(a.str("--url"));
    if (!ep) return usage_error("loadtest", ep.error().to_string());
    if (!a.has("--researcher")) return usage_error("loadtest", "--url needs --researcher NAME");
    o.endpoint = *ep;
    o.researcher_username = a.str("--researcher");
    o.researcher_password =
        password_from(a, "--researcher-password-file", "GRASPLAB_RESEARCHER_PASSWORD");
  } else {
#ifdef GRASPLAB_BOTS_WITH_LAB
    LabHostOptions ho;
    ho.db_path = a.str("--db");
    ho.sim_speed = speed;
    Result<std::unique_ptr<LabHost>> h = LabHost::start(ho);
    if (!h) {
      std::fprintf(stderr, "grasplab loadtest: %s\n", h.error().to_string().c_str());
      return 1;
    }
    host = std::move(*h);
    o.endpoint = host->endpoint();
    o.researcher_username = host->researcher_username();
    o.researcher_password = host->researcher_password();
    o.server_pid = static_cast<int>(::getpid());
    LabHost* raw_host = host.get();
    o.server_note = [raw_host] { return raw_host->server_note(); };
    print_line("server in this process on " + o.endpoint.origin() +
               " (CPU and RSS are this process's: server and bots together)");
#else
    (void)speed;
    return usage_error("loadtest", "without --url this needs a build with the live lab");
#endif
  }
  if (!a.has("--no-baseline"))
    o.bare_loop = [&](int threads, double seconds) {
      return bare_render_encode_fps(threads, seconds, o.quality);
    };
  char cores[120];
  std::snprintf(cores, sizeof cores, "machine: %u hardware threads; steps of %.0f s at %d fps",
                std::thread::hardware_concurrency(), o.seconds, o.fps);
  print_line(cores);
  Result<LoadReport> r = run_load(o);
  if (!r) {
    std::fprintf(stderr, "grasplab loadtest: %s\n", r.error().to_string().c_str());
    return 1;
  }
  return 0;
}

}  // namespace grasplab::bots
