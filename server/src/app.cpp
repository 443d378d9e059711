// App: construction, the request pipeline (route -> authenticate -> access
// rule -> Origin/CSRF -> content type -> handler), metrics and JSON views.
#include "grasplab/server/app.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "app_impl.hpp"
#include "grasplab/storage/pg_store.hpp"
#include "grasplab/storage/sqlite_store.hpp"

namespace grasplab::server {

// ---- StorePool ------------------------------------------------------------------

void StorePool::add(std::unique_ptr<storage::Store> s) {
  std::lock_guard lock(mu_);
  free_.push_back(std::move(s));
  cv_.notify_one();
}

StorePool::Lease StorePool::acquire() {
  std::unique_lock lock(mu_);
  cv_.wait(lock, [&] { return !free_.empty(); });
  auto s = std::move(free_.back());
  free_.pop_back();
  return Lease(*this, std::move(s));
}

void StorePool::put_back(std::unique_ptr<storage::Store> s) {
  std::lock_guard lock(mu_);
  free_.push_back(std::move(s));
  cv_.notify_one();
}

// ---- helpers --------------------------------------------------------------------

std::int64_t RequestContext::now_ms() const {
  return app.clock->now_ms();
}

void App::Impl::log(const std::string& line) const {
  if (config.log) {
    config.log(line);
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
}

std::string App::Impl::session_cookie(const std::string& token, std::int64_t max_age_s,
                                      bool tls) const {
  std::string c = std::string(kSessionCookie) + "=" + token +
                  "; Path=/; HttpOnly; SameSite=Strict; Max-Age=" + std::to_string(max_age_s);
  if (tls || config.secure_cookies) c += "; Secure";
  return c;
}

Status require_json_content(const HttpRequest& req) {
  if (req.body.empty()) return ok_status();
  std::string ct = req.header("content-type");
  const auto semi = ct.find(';');
  if (semi != std::string::npos) ct = ct.substr(0, semi);
  while (!ct.empty() && ct.back() == ' ') ct.pop_back();
  if (!iequals(ct, "application/json"))
    return make_error("unsupported_media_type", "request body must be application/json",
                      "content-type");
  return ok_status();
}

json user_json(const storage::User& u) {
  json j = {{"id", u.id},
            {"username", u.username},
            {"role", std::string(storage::to_string(u.role))},
            {"anonymous", u.anonymous},
            {"disabled", u.disabled},
            {"created_at_ms", u.created_at_ms}};
  j["email"] = u.email ? json(*u.email) : json(nullptr);
  return j;
}

namespace {
json opt(const std::optional<std::int64_t>& v) {
  return v ? json(*v) : json(nullptr);
}
json opt(const std::optional<std::string>& v) {
  return v ? json(*v) : json(nullptr);
}
}  // namespace

json study_json(const storage::Study& s) {
  return {{"id", s.id},
          {"name", s.name},
          {"description", s.description},
          {"start_ms", opt(s.start_ms)},
          {"end_ms", opt(s.end_ms)},
          {"session_length_s", s.session_length_s},
          {"repeatable", s.repeatable},
          {"anonymous_allowed", s.anonymous_allowed},
          {"status", std::string(storage::to_string(s.status))},
          {"created_by", opt(s.created_by)},
          {"created_at_ms", s.created_at_ms},
          {"platform", std::string(storage::to_string(s.platform))},
          {"completion_redirect", s.completion_redirect},
          {"repeat_rule", std::string(storage::to_string(s.repeat_rule))},
          {"consent_text", s.consent_text},
          {"open_path", s.open_token ? json("/s/" + *s.open_token) : json(nullptr)}};
}

json participant_json(const storage::StudyParticipant& p) {
  return {{"study_id", p.study_id},
          {"user_id", p.user_id},
          {"platform", std::string(storage::to_string(p.platform))},
          {"platform_pid", opt(p.platform_pid)},
          {"platform_study_id", opt(p.platform_study_id)},
          {"platform_session_id", opt(p.platform_session_id)},
          {"attempt", p.attempt},
          {"consent", std::string(storage::to_string(p.consent))},
          {"consent_at_ms", opt(p.consent_at_ms)},
          {"created_at_ms", p.created_at_ms}};
}

json condition_json(const storage::Condition& c) {
  return {{"id", c.id},
          {"study_id", c.study_id},
          {"name", c.name},
          {"feedback", std::string(storage::to_string(c.feedback))},
          {"interface_layout", c.interface_layout}};
}

json environment_json(const storage::Environment& e) {
  return {{"id", e.id},
          {"name", e.name},
          {"object_set", e.object_set},
          {"seed", e.seed},
          {"scene_version", e.scene_version},
          {"created_at_ms", e.created_at_ms},
          {"updated_at_ms", e.updated_at_ms}};
}

json slot_json(const storage::Slot& s) {
  return {{"id", s.id},
          {"study_id", s.study_id},
          {"environment_id", opt(s.environment_id)},
          {"start_ms", s.start_ms},
          {"end_ms", s.end_ms},
          {"capacity", s.capacity},
          {"booked", s.booked}};
}

json session_json(const storage::ParticipantSession& s) {
  return {{"id", s.id},
          {"user_id", s.user_id},
          {"study_id", s.study_id},
          {"condition_id", s.condition_id},
          {"environment_id", s.environment_id},
          {"slot_id", opt(s.slot_id)},
          {"started_at_ms", s.started_at_ms},
          {"ended_at_ms", opt(s.ended_at_ms)},
          {"status", std::string(storage::to_string(s.status))},
          {"score", s.score},
          {"completion_code", opt(s.completion_code)},
          {"measures",
           {{"successful_pickups", s.measures.successful_pickups},
            {"failed_pickups", s.measures.failed_pickups},
            {"successful_placements", s.measures.successful_placements},
            {"failed_placements", s.measures.failed_placements}}}};
}

// ---- the request pipeline ---------------------------------------------------------

namespace {

bool role_allows(Access a, const std::optional<Identity>& who) {
  switch (a) {
    case Access::undeclared:
      return false;
    case Access::public_:
      return true;
    case Access::authenticated:
      return who.has_value();
    case Access::participant:
      return who && who->user.role == storage::Role::participant;
    case Access::researcher:
      return who && (who->user.role == storage::Role::researcher ||
                     who->user.role == storage::Role::admin);
    case Access::admin:
      return who && who->user.role == storage::Role::admin;
  }
  return false;
}

// Origin allowed for a state-changing request. Absent Origin (scripts,
// same-origin requests of old browsers) is accepted; the CSRF token still
// protects signed-in requests.
bool origin_ok(const App::Impl& app, const HttpRequest& req) {
  if (!req.has_header("origin")) return true;
  const std::string origin = req.header("origin");
  if (!app.config.allowed_origins.empty()) {
    for (const auto& o : app.config.allowed_origins)
      if (origin == o) return true;
    return false;
  }
  const std::string host = req.header("host");
  if (host.empty()) return false;
  return origin == "http://" + host || origin == "https://" + host;
}

}  // namespace

HttpResponse App::Impl::dispatch(const HttpRequest& req) {
  const RouteMatch m = router.match(req.method, req.path);
  if (!m.route) {
    if (m.method_mismatch) {
      auto r = error_reply(
          405, "method_not_allowed",
          "method " + req.method + " is not allowed here; use " + m.allowed_methods, "method");
      r.set_header("Allow", m.allowed_methods);
      return r;
    }
    return error_reply(404, "not_found", "no route for " + req.method + " " + req.path, "path");
  }
  const Route& route = *m.route;
  const RouteInfo& info = route.info;
  if (info.access == Access::undeclared)
    return error_reply(500, "internal", "route has no access rule", "path");

  // the static catch-all and /healthz, /metrics need no database
  const bool needs_db = info.pattern.rfind("/api/", 0) == 0 || info.pattern.rfind("/p/", 0) == 0 ||
                        info.pattern.rfind("/s/", 0) == 0;
  std::optional<StorePool::Lease> lease;
  RequestContext ctx{req, m.params, std::nullopt, *this, nullptr};
  if (needs_db) {
    lease.emplace(stores.acquire());
    ctx.db_lease = &*lease;
    // authenticate by the session cookie
    if (auto tok = req.cookie(kSessionCookie); tok && !tok->empty() && tok->size() <= 128) {
      const std::string h = token_digest(*tok);
      auto s = (*lease)->auth().find_session(h, clock->now_ms());
      if (s.ok()) {
        auto u = (*lease)->users().get(s->user_id);
        if (u.ok() && !u->disabled) ctx.who = Identity{std::move(u.value()), *tok, h};
      } else if (s.error().code != "not_found") {
        return error_reply(s.error());
      }
    }
  }

  // the access rule
  if (!role_allows(info.access, ctx.who)) {
    if (!ctx.who) return error_reply(401, "unauthenticated", "sign in to use " + info.pattern, "");
    return error_reply(403, "forbidden",
                       "role " + std::string(storage::to_string(ctx.who->user.role)) +
                           " may not use " + info.method + " " + info.pattern + " (needs " +
                           std::string(to_string(info.access)) + ")",
                       "");
  }

  // state-changing: Origin, then the CSRF token when the route acts with the
  // authority of the signed-in account (public routes such as login do not)
  if (info.state_changing()) {
    if (!origin_ok(*this, req))
      return error_reply(403, "bad_origin",
                         "Origin '" + req.header("origin").substr(0, 200) + "' is not allowed",
                         "origin");
    if (ctx.who && info.access != Access::public_) {
      const std::string sent = req.header("x-csrf-token");
      if (sent.empty())
        return error_reply(403, "csrf", "missing X-CSRF-Token header", "x-csrf-token");
      if (!constant_time_equals(sent, csrf_token_for(ctx.who->session_token)))
        return error_reply(403, "csrf", "X-CSRF-Token does not match the session", "x-csrf-token");
    }
    // upload routes carry archives and multipart forms: their handlers
    // check the content type themselves
    const auto uploads = App::upload_paths();
    const bool upload = req.method == "POST" &&
                        std::find(uploads.begin(), uploads.end(), req.path) != uploads.end();
    if (!upload)
      if (auto st = require_json_content(req); !st) return error_reply(st.error());
  }
  return route.handler(ctx);
}

HttpResponse App::handle(const HttpRequest& req) {
  const auto t0 = std::chrono::steady_clock::now();
  HttpResponse res;
  std::string route_label = "unmatched";
  try {
    const RouteMatch m = impl_->router.match(req.method, req.path);
    if (m.route) route_label = m.route->info.pattern;
    res = impl_->dispatch(req);
    // a browser navigating to a page or a link sees a readable page, never
    // a JSON error body (the API under /api/ always answers JSON)
    if (res.status >= 400 && res.content_type.rfind("application/json", 0) == 0 &&
        req.path.rfind("/api/", 0) != 0 && wants_html_page(req))
      res = html_error_page(res);
  } catch (const std::exception& e) {
    impl_->log(std::string("handler exception: ") + e.what());
    impl_->metrics.add("grasplab_http_handler_exceptions_total", {});
    res = error_reply(500, "internal", "internal error");
  } catch (...) {
    impl_->metrics.add("grasplab_http_handler_exceptions_total", {});
    res = error_reply(500, "internal", "internal error");
  }
  // never log participant link tokens
  if (route_label == "/p/{token}" || route_label == "/s/{token}") res.log_target = route_label;
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string method = req.method == "HEAD" ? "GET" : req.method;
  const std::string labels = "method=\"" + Metrics::escape_label(method) + "\",route=\"" +
                             Metrics::escape_label(route_label) + "\"";
  impl_->metrics.add("grasplab_http_requests_total",
                     labels + ",status=\"" + std::to_string(res.status) + "\"");
  impl_->metrics.add("grasplab_http_request_duration_seconds_sum", labels, secs);
  impl_->metrics.add("grasplab_http_request_duration_seconds_count", labels);
  if (res.status >= 400)
    impl_->metrics.add("grasplab_http_errors_total",
                       "status=\"" + std::to_string(res.status) + "\"");
  return res;
}

Result<App::UpgradeIdentity> App::authenticate_upgrade(const HttpRequest& req) {
  if (!origin_ok(*impl_, req))
    return make_error("bad_origin",
                      "Origin '" + req.header("origin").substr(0, 200) + "' is not allowed",
                      "origin");
  std::optional<std::string> token = req.cookie(kSessionCookie);
  const std::string auth = req.header("authorization");
  if (!token && auth.rfind("Bearer ", 0) == 0) token = auth.substr(7);
  if (!token || token->empty() || token->size() > 128)
    return make_error("unauthenticated", "sign in before opening a live session", "");
  auto lease = impl_->stores.acquire();
  auto s = lease->auth().find_session(token_digest(*token), impl_->clock->now_ms());
  if (!s) {
    if (s.error().code == "not_found")
      return make_error("unauthenticated", "session unknown or expired", "");
    return s.error();
  }
  auto u = lease->users().get(s->user_id);
  if (!u) return u.error();
  if (u->disabled) return make_error("unauthenticated", "account is disabled", "");
  return UpgradeIdentity{u->id, u->username, std::string(storage::to_string(u->role)),
                         u->anonymous};
}

// ---- live sessions ---------------------------------------------------------------------

void App::set_live_session_ender(LiveSessionEnder ender) {
  impl_->live_session_ender = std::move(ender);
}

void App::set_object_services(ObjectServices services) {
  impl_->object_services = std::move(services);
}

Status App::finish_participant_session(std::int64_t session_id, const std::string& completion_code,
                                       bool aborted) {
  auto lease = impl_->stores.acquire();
  auto s = lease->sessions().get(session_id);
  if (!s) return s.error();
  // the worker may have stored the end already (its own DbWriter); the
  // link's code and the hand-off of the environment still happen here
  auto ended =
      finish_session(*impl_, *lease, *s, impl_->clock->now_ms(),
                     aborted ? storage::SessionStatus::aborted : storage::SessionStatus::completed,
                     completion_code);
  if (!ended) return ended.error();
  return ok_status();
}

Result<std::int64_t> App::participant_session_deadline(std::int64_t session_id) {
  auto lease = impl_->stores.acquire();
  auto s = lease->sessions().get(session_id);
  if (!s) return s.error();
  auto study = lease->studies().get_study(s->study_id);
  if (!study) return study.error();
  return session_deadline(*lease, *s, *study);
}

// ---- construction ---------------------------------------------------------------------

App::App(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
App::~App() = default;

std::vector<RouteInfo> App::routes() const {
  return impl_->router.routes();
}
Metrics& App::metrics() {
  return impl_->metrics;
}
EnvironmentPool& App::environments() {
  return impl_->environments;
}
const AppConfig& App::config() const {
  return impl_->config;
}

namespace {
Status validate(const AppConfig& c) {
  if (c.db_path.empty()) return make_error("invalid_argument", "a database path is required", "db");
  if (c.session_ttl_s < 60 || c.session_ttl_s > 30LL * 24 * 3600)
    return make_error("invalid_argument", "session_ttl_s must be in [60, 2592000]",
                      "session_ttl_s");
  if (c.reset_token_ttl_s < 60 || c.reset_token_ttl_s > 7LL * 24 * 3600)
    return make_error("invalid_argument", "reset_token_ttl_s must be in [60, 604800]",
                      "reset_token_ttl_s");
  if (c.queue_liveness_s < 5 || c.queue_liveness_s > 3600)
    return make_error("invalid_argument", "queue_liveness_s must be in [5, 3600]",
                      "queue_liveness_s");
  if (c.hash_threads < 1 || c.hash_threads > 16)
    return make_error("invalid_argument", "hash_threads must be in [1, 16]", "hash_threads");
  if (c.hash_queue < 0 || c.hash_queue > 256)
    return make_error("invalid_argument", "hash_queue must be in [0, 256]", "hash_queue");
  if (c.db_connections < 1 || c.db_connections > 64)
    return make_error("invalid_argument", "db_connections must be in [1, 64]", "db_connections");
  for (const auto& o : c.allowed_origins)
    if (o.rfind("http://", 0) != 0 && o.rfind("https://", 0) != 0)
      return make_error("invalid_argument", "allowed origin '" + o + "' must start with http(s)://",
                        "allowed_origins");
  return ok_status();
}
}  // namespace

// Crash recovery at start: a participant session still `active` belongs to
// a process that is gone (a clean stop ends every session first). It is
// closed as aborted with its score and measures as last stored, and its
// end (reason server_lost) goes into its event log; its environment is
// free (the pool starts empty) and the live lab restores the environment's
// last saved scene for the next participant.
static Status close_lost_sessions(App::Impl& app, storage::Store& db) {
  auto studies = db.studies().list_studies();
  if (!studies) return studies.error();
  const std::int64_t now = app.clock->now_ms();
  int closed = 0;
  for (const storage::Study& study : *studies) {
    std::int64_t after = 0;
    for (;;) {
      auto page = db.sessions().list_by_study(study.id, after, 500);
      if (!page) return page.error();
      for (const storage::ParticipantSession& s : *page) {
        after = std::max(after, s.id);
        if (s.status != storage::SessionStatus::active) continue;
        if (auto st = db.sessions().end(s.id, now, storage::SessionStatus::aborted, std::nullopt);
            !st && st.error().code != "conflict")
          return st.error();
        storage::NewEvent e;
        e.session_id = s.id;
        e.time_ms = now;
        e.type = "session_end";
        e.payload_json = json{{"reason", "server_lost"},
                              {"score", s.score},
                              {"measures",
                               {{"successful_pickups", s.measures.successful_pickups},
                                {"failed_pickups", s.measures.failed_pickups},
                                {"successful_placements", s.measures.successful_placements},
                                {"failed_placements", s.measures.failed_placements}}}}
                             .dump();
        if (auto id = db.events().append(e); !id) return id.error();
        ++closed;
      }
      if (page->size() < 500) break;
    }
  }
  // Walk-in queue entries still waiting belong to participants who polled
  // the previous process (their pages and bots give up when it goes): they
  // leave the queue, so they never hold an environment someone polling
  // this process could use.
  int left = 0;
  for (const storage::Study& study : *studies) {
    auto waiting = db.schedule().waiting_entries(study.id);
    if (!waiting) return waiting.error();
    for (const storage::QueueEntry& q : *waiting) {
      if (auto st = db.schedule().leave_queue(q.id, now); !st) return st;
      ++left;
    }
  }
  if (closed > 0 || left > 0)
    app.log("crash recovery: " + std::to_string(closed) +
            " participant session(s) left active by a previous process closed as aborted "
            "(server_lost); " +
            std::to_string(left) + " waiting queue entr" + (left == 1 ? "y" : "ies") + " expired");
  return ok_status();
}

Result<std::unique_ptr<App>> App::create(AppConfig config) {
  if (auto st = validate(config); !st) return st.error();
  if (auto st = init_security(); !st) return st.error();
  auto impl = std::make_unique<Impl>();
  impl->config = std::move(config);
  impl->clock = impl->config.clock ? impl->config.clock : &impl->system_clock;

  storage::SqliteOptions so;
  so.sync = impl->config.db_sync_full ? storage::SyncMode::full : storage::SyncMode::normal;
  for (int i = 0; i < impl->config.db_connections; ++i) {
    auto s =
        storage::open_store(impl->config.db_path, storage::StoreOptions{.sqlite = so, .pg = {}});
    if (!s) return s.error();
    impl->stores.add(std::move(s.value()));
  }
  impl->hasher = std::make_unique<PasswordHasher>(impl->config.kdf);
  impl->login_account_limiter =
      std::make_unique<RateLimiter>(*impl->clock, impl->config.login_per_account);
  impl->login_ip_limiter = std::make_unique<RateLimiter>(*impl->clock, impl->config.login_per_ip);
  impl->hashing_ip_limiter =
      std::make_unique<RateLimiter>(*impl->clock, impl->config.hashing_per_ip);
  impl->hash_pool = std::make_unique<HashPool>(impl->config.hash_threads,
                                               static_cast<std::size_t>(impl->config.hash_queue),
                                               impl->config.before_hash);
  impl->static_files = std::make_unique<StaticFiles>(impl->config.web_root);
  if (!impl->config.web_root.empty() && !impl->static_files->enabled())
    return make_error("invalid_argument",
                      "web root '" + impl->config.web_root + "' is not a directory", "web_root");

  // environments known to the database join the pool
  {
    auto lease = impl->stores.acquire();
    auto envs = lease->environments().list();
    if (!envs) return envs.error();
    for (const auto& e : *envs) impl->environments.add(e.id);
    // crash recovery: sessions a dead process left active are closed
    if (auto st = close_lost_sessions(*impl, *lease); !st) return st.error();
  }
  impl->started_at_ms = impl->clock->now_ms();

  auto& m = impl->metrics;
  m.describe("grasplab_http_requests_total", "HTTP requests by method, route and status.",
             "counter");
  m.describe("grasplab_http_request_duration_seconds_sum",
             "Total handling time of HTTP requests by route (seconds).", "counter");
  m.describe("grasplab_http_request_duration_seconds_count",
             "Number of handled HTTP requests by route.", "counter");
  m.describe("grasplab_http_errors_total", "HTTP responses with status >= 400 by status.",
             "counter");
  m.describe("grasplab_http_handler_exceptions_total",
             "Handler exceptions caught at the boundary (a bug).", "counter");
  m.describe("grasplab_logins_total", "Login attempts by result.", "counter");
  Impl* raw = impl.get();
  m.gauge_callback("grasplab_environments_total", "Environments in this process.",
                   [raw] { return static_cast<double>(raw->environments.size()); });
  m.gauge_callback("grasplab_environments_free", "Environments free for a participant.",
                   [raw] { return static_cast<double>(raw->environments.free_count()); });
  m.gauge_callback("grasplab_participant_sessions_active",
                   "Participant sessions holding an environment.", [raw] {
                     double n = 0;
                     for (const auto& e : raw->environments.snapshot())
                       if (e.holder_session_id) n += 1;
                     return n;
                   });

  // the route table: health and metrics, accounts, studies, static files last
  auto& r = impl->router;
  r.add("GET", "/healthz", Access::public_, "liveness: {\"status\":\"ok\"}", [](RequestContext&) {
    return json_reply(200, {{"status", "ok"}});
  });
  r.add("GET", "/metrics", Access::public_, "Prometheus text metrics", [raw](RequestContext&) {
    HttpResponse res;
    res.content_type = "text/plain; version=0.0.4; charset=utf-8";
    res.body = raw->metrics.render();
    res.set_header("Cache-Control", "no-store");
    return res;
  });
  register_account_routes(*impl);
  register_study_routes(*impl);
  register_research_routes(*impl);
  register_object_routes(*impl);
  r.add("GET", "/api/admin/routes", Access::admin, "the route table with access rules",
        [raw](RequestContext&) {
          json arr = json::array();
          for (const auto& ri : raw->router.routes())
            arr.push_back({{"method", ri.method},
                           {"pattern", ri.pattern},
                           {"access", std::string(to_string(ri.access))},
                           {"summary", ri.summary}});
          return json_reply(200, {{"routes", arr}});
        });
  r.add("GET", "/{path...}", Access::public_, "static files of the web pages (web root)",
        [raw](RequestContext& ctx) {
          const std::string& p = ctx.params.at("path");
          if (p == "api" || p.rfind("api/", 0) == 0)
            return error_reply(404, "not_found", "no route for GET " + ctx.req.path, "path");
          return raw->static_files->serve(ctx.req, p);
        });
  return std::unique_ptr<App>(new App(std::move(impl)));
}

}  // namespace grasplab::server
