#include "grasplab/bots/lab_api.hpp"

#include <chrono>
#include <thread>

#include "grasplab/bots/http_client.hpp"
#include "json_get.hpp"

namespace grasplab::bots {

using json = nlohmann::json;
using Steady = std::chrono::steady_clock;

LabApi::LabApi(Endpoint endpoint, int timeout_ms)
    : endpoint_(std::move(endpoint)),
      http_(std::make_unique<HttpClient>(endpoint_.host, endpoint_.port,
                                         ClientOptions{false, timeout_ms, 64u << 20})) {}
LabApi::~LabApi() = default;
LabApi::LabApi(LabApi&&) noexcept = default;
LabApi& LabApi::operator=(LabApi&&) noexcept = default;

Result<ApiReply> LabApi::call(const std::string& method, const std::string& path,
                              const json& body) {
  if (!is_loopback_host(endpoint_.host))
    return make_error("invalid_argument", "not a loopback address", "url");
  std::vector<std::pair<std::string, std::string>> headers = {{"Origin", endpoint_.origin()}};
  std::string text;
  if (method == "POST" || method == "PATCH" || method == "PUT") {
    headers.emplace_back("Content-Type", "application/json");
    text = body.dump();
  }
  if (!csrf_.empty()) headers.emplace_back("X-CSRF-Token", csrf_);
  Result<ClientResponse> r = http_->request(method, path, text, headers);
  if (!r) return r.error();
  ApiReply out;
  out.status = r->status;
  if (!r->body.empty()) {
    out.body = json::parse(r->body, nullptr, false);
    if (out.body.is_discarded()) out.body = json::object();
  } else {
    out.body = json::object();
  }
  if (out.status < 200 || out.status > 299) {
    std::string code = "http_" + std::to_string(out.status), message, field;
    const json& e = jget(out.body, "error");
    code = jstr(e, "code", code);
    message = jstr(e, "message");
    field = jstr(e, "field");
    return make_error(
        code, method + " " + path + " -> " + std::to_string(out.status) + ": " + message, field);
  }
  if (jget(out.body, "csrf_token").is_string()) csrf_ = jstr(out.body, "csrf_token");
  return out;
}

Status LabApi::login(const std::string& username, const std::string& password) {
  Result<ApiReply> r =
      call("POST", "/api/auth/login", {{"username", username}, {"password", password}});
  if (!r) return r.error();
  return ok_status();
}

Result<std::int64_t> LabApi::enter_link(const std::string& token) {
  Result<ApiReply> r = call("POST", "/api/participant/enter", {{"token", token}});
  if (!r) return r.error();
  const std::int64_t id = jint(r->body, "study_id");
  if (id <= 0) return make_error("protocol", "participant/enter reply has no study_id", "study_id");
  return id;
}

namespace {

bool stopped(const std::atomic<bool>* stop) {
  return stop && stop->load();
}

// Sleeps up to `seconds` in short steps, returning early on stop.
void nap(double seconds, const std::atomic<bool>* stop) {
  const auto until = Steady::now() + wall_seconds(seconds);
  while (Steady::now() < until && !stopped(stop))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

}  // namespace

Result<EnteredSession> LabApi::join_study(std::int64_t study_id, double max_wait_s, double poll_s,
                                          const std::atomic<bool>* stop) {
  const auto t0 = Steady::now();
  const auto deadline = t0 + wall_seconds(max_wait_s);
  const std::string sid = std::to_string(study_id);
  std::int64_t queue_entry = 0;  // 0: not queued
  // bounded: at most one poll per poll_s until the deadline
  const int max_polls = static_cast<int>(max_wait_s / std::max(0.05, poll_s)) + 4;
  for (int poll = 0; poll < max_polls; ++poll) {
    if (stopped(stop)) return make_error("stopped", "stopped while waiting to enter");
    if (Steady::now() > deadline)
      return make_error("timeout", "no session within " + std::to_string(max_wait_s) + " s");
    Result<ApiReply> st = call("GET", "/api/me/session?study_id=" + sid);
    if (!st) return st.error();
    const json& s = st->body;
    const std::string state = jstr(s, "state");
    if (state == "ended")
      return make_error("conflict", "the participant's session in this study has ended");
    if (state == "enter" || state == "active") break;
    if (state == "wait") {
      const double until = jnum(s, "seconds_until_start", poll_s);
      nap(std::min(std::max(until, 0.05), std::max(poll_s, 0.05) * 4), stop);
      continue;
    }
    // no booking: walk-in queue
    if (queue_entry == 0) {
      Result<ApiReply> q = call("POST", "/api/studies/" + sid + "/queue");
      if (!q) {
        if (q.error().code != "conflict") return q.error();  // already queued is fine
      } else if (jint(jget(q->body, "queue"), "entry_id") > 0) {
        queue_entry = jint(jget(q->body, "queue"), "entry_id");
        if (jstr(jget(q->body, "queue"), "status") == "assigned") break;
      }
    } else {
      Result<ApiReply> q = call("GET", "/api/queue/" + std::to_string(queue_entry));
      if (!q) return q.error();
      const std::string status = jstr(jget(q->body, "queue"), "status");
      if (status == "assigned") break;
      if (status == "left") queue_entry = 0;
    }
    nap(poll_s, stop);
  }
  Result<ApiReply> e = call("POST", "/api/studies/" + sid + "/enter");
  if (!e) return e.error();
  EnteredSession out;
  const json& b = e->body;
  out.session_id = jint(jget(b, "session"), "id");
  out.condition_id = jint(jget(b, "session"), "condition_id");
  out.environment_id = jint(jget(b, "session"), "environment_id");
  out.feedback = jstr(jget(b, "condition"), "feedback");
  if (!out.condition_id) out.condition_id = jint(jget(b, "condition"), "id");
  out.seconds_remaining = jnum(b, "seconds_remaining");
  out.queue_wait_s = std::chrono::duration<double>(Steady::now() - t0).count();
  return out;
}

std::string LabApi::session_token() const {
  auto it = http_->cookies().find("grasplab_session");
  return it == http_->cookies().end() ? std::string() : it->second;
}

std::string LabApi::cookie_header() const {
  const std::string t = session_token();
  return t.empty() ? std::string() : "grasplab_session=" + t;
}

}  // namespace grasplab::bots
