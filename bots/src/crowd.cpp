#include "grasplab/bots/crowd.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <thread>

#include "grasplab/bots/lab_api.hpp"
#include "json_get.hpp"

namespace grasplab::bots {

using json = nlohmann::json;
using Steady = std::chrono::steady_clock;

namespace {

// Pages through a list route (`key` array, `after_id` paging).
Result<std::vector<json>> list_all(LabApi& api, const std::string& path, const char* key) {
  std::vector<json> out;
  std::int64_t after = 0;
  for (int page = 0; page < 1000; ++page) {
    const std::string sep = path.find('?') == std::string::npos ? "?" : "&";
    Result<ApiReply> r =
        api.call("GET", path + sep + "limit=1000&after_id=" + std::to_string(after));
    if (!r) return r.error();
    const json& items = jget(r->body, key);
    if (!items.is_array() || items.empty()) break;
    for (const json& j : items) out.push_back(j);
    const std::int64_t last = jint(items.back(), "id", 0);
    if (last <= after || items.size() < 1000) break;
    after = last;
  }
  return out;
}

}  // namespace

std::string CrowdReport::text() const {
  std::string s;
  char line[512];
  std::snprintf(line, sizeof line, "crowd run: study %lld, %zu bots, %.0f s wall\n",
                static_cast<long long>(study_id), bots.size(), wall_seconds);
  s += line;
  s += "per condition (server measures, paper Fig. 9):\n";
  s += "  condition            feedback  participants  pickups ok  failed  placements ok  failed  "
       "correct placement  mean score\n";
  for (const ConditionSummary& c : conditions) {
    std::snprintf(line, sizeof line, "  %-20s %-8s  %12d  %10d  %6d  %13d  %6d  %16.1f%%  %10.1f\n",
                  c.name.substr(0, 20).c_str(), c.feedback.c_str(), c.participants,
                  c.successful_pickups, c.failed_pickups, c.successful_placements,
                  c.failed_placements, 100.0 * c.correct_placement_rate, c.mean_score);
    s += line;
  }
  s += "per profile (bot counters):\n";
  s += "  profile  bots  attempts  pickups ok  failed  success rate  placements ok/failed  "
       "labels (mistaken)  bot-hours  demos/bot-hour\n";
  for (const ProfileSummary& p : profiles) {
    std::snprintf(line, sizeof line,
                  "  %-7s  %4d  %8d  %10d  %6d  %11.1f%%  %10d / %-6d  %8d (%d)  %9.3f  %14.1f\n",
                  std::string(to_string(p.profile)).c_str(), p.bots, p.attempts, p.pickups_ok,
                  p.pickups_failed, 100.0 * p.success_rate(), p.placements_ok, p.placements_failed,
                  p.labels, p.labels_mistaken, p.bot_hours, p.demos_per_bot_hour());
    s += line;
  }
  std::snprintf(line, sizeof line,
                "demonstrations stored: %d (%d labelled); protocol errors from bots: %d\n",
                demonstrations, labelled_demonstrations, protocol_errors);
  s += line;
  s += "assignments:";
  for (const auto& [cid, n] : assignments) {
    std::snprintf(line, sizeof line, " condition %lld: %d;", static_cast<long long>(cid), n);
    s += line;
  }
  s += "\n";
  return s;
}

Result<CrowdReport> run_crowd(const CrowdOptions& opt) {
  if (opt.participants < 1 || opt.participants > 1000)
    return make_error("out_of_range", "participants must be 1..1000", "participants");
  if (opt.profiles.empty())
    return make_error("invalid_argument", "at least one profile", "profiles");
  if (opt.session_length_s < 60 || opt.session_length_s > 86400)
    return make_error("out_of_range", "session length must be 60..86400 s", "session_length_s");
  const auto t0 = Steady::now();
  auto log = [&](const std::string& s) {
    if (opt.log) opt.log(s);
  };
  LabApi api(opt.endpoint);
  if (Status s = api.login(opt.researcher_username, opt.researcher_password); !s) return s.error();

  CrowdReport rep;
  std::int64_t study = opt.study_id;
  double session_length = opt.session_length_s;
  if (study <= 0) {
    Result<ApiReply> r = api.call("POST", "/api/studies",
                                  {{"name", opt.study_name},
                                   {"description", "scripted participants (grasplab crowd)"},
                                   {"session_length_s", static_cast<int>(opt.session_length_s)},
                                   {"anonymous_allowed", true},
                                   {"status", "active"}});
    if (!r) return r.error();
    study = jint(jget(r->body, "study"), "id");
  } else {
    Result<ApiReply> r = api.call("GET", "/api/studies/" + std::to_string(study));
    if (!r) return r.error();
    session_length = jnum(jget(r->body, "study"), "session_length_s", session_length);
  }
  rep.study_id = study;
  const std::string sid = std::to_string(study);

  // environments
  Result<ApiReply> envs = api.call("GET", "/api/environments");
  if (!envs) return envs.error();
  int env_count = 0;
  if (jget(envs->body, "environments").is_array())
    env_count = static_cast<int>(jget(envs->body, "environments").size());
  for (int i = env_count; i < opt.environments; ++i) {
    const std::string name = "crowd-" + sid + "-" + std::to_string(i + 1);
    Result<ApiReply> e = api.call(
        "POST", "/api/environments",
        {{"name", name}, {"object_set", "default"}, {"seed", static_cast<std::int64_t>(i + 1)}});
    if (!e) return e.error();
    ++env_count;
  }
  if (env_count == 0)
    return make_error("invalid_argument", "the server has no environments (use --environments)",
                      "environments");

  // one-time links, one per participant
  std::vector<std::string> tokens;
  for (int made = 0; made < opt.participants;) {
    const int n = std::min(1000, opt.participants - made);
    Result<ApiReply> r = api.call("POST", "/api/studies/" + sid + "/links", {{"count", n}});
    if (!r) return r.error();
    for (const json& l : jget(r->body, "links"))
      if (jget(l, "token").is_string()) tokens.push_back(jstr(l, "token"));
    made += n;
  }
  log("study " + sid + ": " + std::to_string(tokens.size()) + " links, " +
      std::to_string(env_count) + " environments");

  // bots: at most `concurrency` at once, each waiting in the walk-in queue
  const int concurrency = std::clamp(opt.concurrency > 0 ? opt.concurrency : env_count, 1,
                                     static_cast<int>(tokens.size()));
  const double budget_s = opt.max_minutes * 60.0;
  std::atomic<bool> stop{false};
  std::atomic<std::size_t> next{0};
  std::mutex mu;
  std::map<std::int64_t, std::size_t> per_condition_count;
  rep.bots.resize(tokens.size());
  auto profile_for = [&](std::int64_t condition) {
    std::lock_guard lock(mu);
    const std::size_t k = per_condition_count[condition]++;
    return opt.profiles[k % opt.profiles.size()];
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < concurrency; ++t)
    threads.emplace_back([&] {
      for (;;) {
        const std::size_t i = next++;
        if (i >= tokens.size() || stop) return;
        BotOptions b;
        b.endpoint = opt.endpoint;
        b.link_token = tokens[i];
        b.profile = opt.profiles[i % opt.profiles.size()];
        b.profile_for_condition = profile_for;
        b.label_error_rate = opt.label_error_rate;
        b.seed = opt.seed * 1000 + i;
        b.camera_fps = opt.camera_fps;
        b.max_session_s = session_length + 30;
        b.max_attempts = std::max(0, opt.attempts_per_bot);
        b.max_queue_wait_s = budget_s;
        b.name = "bot" + std::to_string(i + 1);
        b.log = opt.log;
        b.verbose = opt.verbose;
        b.stop = &stop;
        BotReport r = run_bot(b);
        if (!r.status) log(b.name + ": " + r.status.error().to_string());
        rep.bots[i] = std::move(r);
      }
    });
  // watchdog: the whole run is bounded
  std::atomic<bool> done{false};
  std::thread watchdog([&] {
    while (!done) {
      if (Steady::now() - t0 > std::chrono::duration<double>(budget_s)) stop = true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  for (std::thread& t : threads) t.join();
  done = true;
  watchdog.join();

  // summaries from the server's records
  Result<ApiReply> conds = api.call("GET", "/api/studies/" + sid + "/conditions");
  if (!conds) return conds.error();
  std::map<std::int64_t, ConditionSummary> by_condition;
  for (const json& c : jget(conds->body, "conditions")) {
    ConditionSummary s;
    s.condition_id = jint(c, "id");
    s.name = jstr(c, "name");
    s.feedback = jstr(c, "feedback");
    by_condition[s.condition_id] = s;
  }
  Result<std::vector<json>> sessions =
      list_all(api, "/api/studies/" + sid + "/sessions", "sessions");
  if (!sessions) return sessions.error();
  std::map<std::int64_t, double> score_sum;
  for (const json& s : *sessions) {
    ConditionSummary& c = by_condition[jint(s, "condition_id")];
    c.condition_id = jint(s, "condition_id");
    ++c.participants;
    const json& m = jget(s, "measures");
    c.successful_pickups += static_cast<int>(jint(m, "successful_pickups"));
    c.failed_pickups += static_cast<int>(jint(m, "failed_pickups"));
    c.successful_placements += static_cast<int>(jint(m, "successful_placements"));
    c.failed_placements += static_cast<int>(jint(m, "failed_placements"));
    score_sum[c.condition_id] += jnum(s, "score", 0);
  }
  for (auto& [id, c] : by_condition) {
    const int placed = c.successful_placements + c.failed_placements;
    c.correct_placement_rate = placed ? double(c.successful_placements) / placed : 0;
    c.mean_score = c.participants ? score_sum[id] / c.participants : 0;
    rep.conditions.push_back(c);
  }
  Result<ApiReply> asg = api.call("GET", "/api/studies/" + sid + "/assignments");
  if (!asg) return asg.error();
  for (const json& a : jget(asg->body, "assignments"))
    rep.assignments.emplace_back(jint(a, "condition_id"),
                                 static_cast<int>(jint(a, "participants")));
  Result<std::vector<json>> demos =
      list_all(api, "/api/studies/" + sid + "/demonstrations", "demonstrations");
  if (!demos) return demos.error();
  rep.demonstrations = static_cast<int>(demos->size());
  for (const json& d : *demos)
    if (jget(d, "label").is_string() && !jstr(d, "label").empty()) ++rep.labelled_demonstrations;

  std::map<Profile, ProfileSummary> by_profile;
  for (const BotReport& b : rep.bots) {
    if (!b.status) continue;
    ProfileSummary& p = by_profile[b.profile];
    p.profile = b.profile;
    ++p.bots;
    p.pickups_ok += b.counters.pickups_ok;
    p.pickups_failed += b.counters.pickups_failed;
    p.attempts += b.counters.attempts;
    p.placements_ok += b.counters.placements_ok;
    p.placements_failed += b.counters.placements_failed;
    p.labels += b.counters.labels;
    p.labels_mistaken += b.counters.labels_mistaken;
    p.bot_hours += b.counters.session_seconds / 3600.0;
    rep.protocol_errors += b.counters.protocol_errors;
  }
  for (auto& [k, p] : by_profile) rep.profiles.push_back(p);
  rep.wall_seconds = std::chrono::duration<double>(Steady::now() - t0).count();
  return rep;
}

}  // namespace grasplab::bots
