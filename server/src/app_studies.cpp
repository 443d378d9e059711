// Study routes: studies, conditions, environments, slots and bookings,
// the session window rule, the walk-in queue, one-time participant links,
// and exports. Time comes from the injectable Clock (AppConfig::clock).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <tuple>

#include "app_impl.hpp"
#include "grasplab/storage/export.hpp"

namespace grasplab::server {

namespace {

namespace fs = std::filesystem;
using storage::Role;

// A handed-off environment not entered within this time goes to the next.
constexpr std::int64_t kReservationTimeoutMs = 120'000;
// Participant links per request.
constexpr std::int64_t kMaxLinksPerRequest = 1000;
// Slots per recurring-slot request.
constexpr std::int64_t kMaxSlotsPerRequest = 500;
constexpr std::int64_t kMaxTimeMs = 32503680000000;  // year 3000

// ---- studies ----------------------------------------------------------------------

// The study's limits of its participants' camera stream (docs/api.md
// "Stream limits"): {"min_fps", "max_fps"} 1..30 and {"min_quality",
// "max_quality"} 10..95, each optional (absent = the server's), min <= max
// when both are given; null or {} = the server's limits. A PATCH replaces
// the whole object. Errors name the member: "stream_limits.max_fps".
Status apply_stream_limits(const JsonBody& b, storage::Study& s) {
  if (!b.has("stream_limits")) return ok_status();
  const json& v = b.raw().at("stream_limits");
  if (v.is_null()) {
    s.stream_limits_json = "{}";
    return ok_status();
  }
  if (!v.is_object())
    return make_error("wrong_type", "stream_limits must be an object or null", "stream_limits");
  auto prefixed = [](Error e) {
    e.field = "stream_limits." + e.field;
    e.message = "stream_limits: " + e.message;
    return e;
  };
  auto body = JsonBody::parse(v.dump(), {"min_fps", "max_fps", "min_quality", "max_quality"});
  if (!body) return prefixed(body.error());
  json out = json::object();
  for (auto [lo, hi, min, max] : {std::tuple{"min_fps", "max_fps", 1, 30},
                                  std::tuple{"min_quality", "max_quality", 10, 95}}) {
    auto a = body->integer(lo, min, max);
    if (!a) return prefixed(a.error());
    auto z = body->integer(hi, min, max);
    if (!z) return prefixed(z.error());
    if (*a && *z && **z < **a)
      return make_error("out_of_range",
                        std::string("stream_limits.") + hi + " must not be below " + lo,
                        std::string("stream_limits.") + hi);
    if (*a) out[lo] = **a;
    if (*z) out[hi] = **z;
  }
  s.stream_limits_json = out.dump();
  return ok_status();
}

// The study as the API shows it: study_json and its stream limits.
json study_reply_json(const storage::Study& s) {
  json j = study_json(s);
  json limits = json::parse(s.stream_limits_json, nullptr, false);
  j["stream_limits"] = limits.is_object() ? limits : json::object();
  return j;
}

// Applies the optional study fields of a body onto `s` (create and edit).
Status apply_study_fields(const JsonBody& b, storage::Study& s, bool require_name) {
  auto name = b.string("name", 1, storage::kMaxName, require_name);
  if (!name) return name.error();
  if (*name) s.name = **name;
  auto desc = b.string("description", 0, storage::kMaxDescription);
  if (!desc) return desc.error();
  if (*desc) s.description = **desc;
  for (const char* f : {"start_ms", "end_ms"}) {
    auto v = b.integer(f, 0, kMaxTimeMs);
    if (!v) return v.error();
    auto& target = std::string(f) == "start_ms" ? s.start_ms : s.end_ms;
    if (b.is_null(f))
      target.reset();
    else if (*v)
      target = **v;
  }
  if (s.start_ms && s.end_ms && *s.end_ms < *s.start_ms)
    return make_error("out_of_range", "end_ms must not be before start_ms", "end_ms");
  auto len =
      b.integer("session_length_s", storage::kMinSessionLengthS, storage::kMaxSessionLengthS);
  if (!len) return len.error();
  if (*len) s.session_length_s = **len;
  auto rep = b.boolean("repeatable");
  if (!rep) return rep.error();
  if (*rep) s.repeatable = **rep;
  auto anon = b.boolean("anonymous_allowed");
  if (!anon) return anon.error();
  if (*anon) s.anonymous_allowed = **anon;
  auto status = b.string("status", 1, 16);
  if (!status) return status.error();
  if (*status) {
    auto st = storage::parse_study_status(**status);
    if (!st) return st.error();
    s.status = *st;
  }
  // crowd platform settings
  auto platform = b.string("platform", 1, 16);
  if (!platform) return platform.error();
  if (*platform) {
    auto p = storage::parse_crowd_platform(**platform, "platform");
    if (!p) return p.error();
    s.platform = *p;
  }
  auto redirect = b.string("completion_redirect", 0, storage::kMaxRedirectUrl);
  if (!redirect) return redirect.error();
  if (*redirect) {
    if (auto st = storage::check_redirect_url("completion_redirect", **redirect); !st) return st;
    s.completion_redirect = **redirect;
  }
  auto rule = b.string("repeat_rule", 1, 16);
  if (!rule) return rule.error();
  if (*rule) {
    auto r = storage::parse_repeat_rule(**rule, "repeat_rule");
    if (!r) return r.error();
    s.repeat_rule = *r;
  }
  auto consent = b.string("consent_text", 0, storage::kMaxDescription);
  if (!consent) return consent.error();
  if (*consent) s.consent_text = **consent;
  return apply_stream_limits(b, s);
}

json study_with_conditions(storage::Store& db, const storage::Study& s) {
  json j = study_reply_json(s);
  json conds = json::array();
  if (auto cs = db.studies().list_conditions(s.id); cs.ok())
    for (const auto& c : *cs) conds.push_back(condition_json(c));
  j["conditions"] = conds;
  return j;
}

HttpResponse list_studies(RequestContext& ctx) {
  TRY_ASSIGN(list, ctx.db().studies().list_studies());
  json arr = json::array();
  for (const auto& s : list) arr.push_back(study_reply_json(s));
  return json_reply(200, {{"studies", arr}});
}

HttpResponse create_study(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(
                    ctx.req.body,
                    {"name", "description", "start_ms", "end_ms", "session_length_s", "repeatable",
                     "anonymous_allowed", "status", "default_conditions", "platform",
                     "completion_redirect", "repeat_rule", "consent_text", "stream_limits"}));
  storage::Study s;
  TRY_STATUS(apply_study_fields(b, s, true));
  TRY_ASSIGN(defaults, b.boolean("default_conditions"));
  storage::NewStudy ns;
  ns.name = s.name;
  ns.description = s.description;
  ns.start_ms = s.start_ms;
  ns.end_ms = s.end_ms;
  ns.session_length_s = s.session_length_s;
  ns.repeatable = s.repeatable;
  ns.anonymous_allowed = s.anonymous_allowed;
  ns.status = s.status;
  ns.platform = s.platform;
  ns.completion_redirect = s.completion_redirect;
  ns.repeat_rule = s.repeat_rule;
  ns.consent_text = s.consent_text;
  ns.stream_limits_json = s.stream_limits_json;
  ns.created_by = ctx.who->user.id;
  ns.created_at_ms = ctx.now_ms();
  auto& db = ctx.db();
  storage::Study created;
  // the study and the paper's three conditions, all or nothing
  auto st = db.transaction([&]() -> Status {
    auto r = db.studies().create_study(ns);
    if (!r) return r.error();
    created = *r;
    if (defaults.value_or(true)) {
      for (auto [name, level] : {std::pair{"none", storage::FeedbackLevel::none},
                                 std::pair{"score", storage::FeedbackLevel::score},
                                 std::pair{"full", storage::FeedbackLevel::full}}) {
        storage::NewCondition nc;
        nc.study_id = created.id;
        nc.name = name;
        nc.feedback = level;
        if (auto c = db.studies().create_condition(nc); !c) return c.error();
      }
    }
    return ok_status();
  });
  TRY_STATUS(st);
  return json_reply(201, {{"study", study_with_conditions(db, created)}});
}

HttpResponse get_study(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(s, ctx.db().studies().get_study(id));
  return json_reply(200, {{"study", study_with_conditions(ctx.db(), s)}});
}

HttpResponse patch_study(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(
      b, JsonBody::parse(ctx.req.body,
                         {"name", "description", "start_ms", "end_ms", "session_length_s",
                          "repeatable", "anonymous_allowed", "status", "platform",
                          "completion_redirect", "repeat_rule", "consent_text", "stream_limits"}));
  TRY_ASSIGN(s, ctx.db().studies().get_study(id));
  TRY_STATUS(apply_study_fields(b, s, false));
  TRY_STATUS(ctx.db().studies().update_study(s));
  TRY_ASSIGN(fresh, ctx.db().studies().get_study(id));
  return json_reply(200, {{"study", study_with_conditions(ctx.db(), fresh)}});
}

HttpResponse list_conditions(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(s, ctx.db().studies().get_study(id));
  TRY_ASSIGN(list, ctx.db().studies().list_conditions(s.id));
  json arr = json::array();
  for (const auto& c : list) arr.push_back(condition_json(c));
  return json_reply(200, {{"conditions", arr}});
}

HttpResponse create_condition(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"name", "feedback", "interface_layout"}));
  TRY_ASSIGN(name, b.string("name", 1, storage::kMaxName, true));
  auto fb_r = b.string("feedback", 1, 16, true);
  if (!fb_r) return error_reply(fb_r.error());
  const std::string fb = fb_r.value().value_or(std::string());
  TRY_ASSIGN(level, storage::parse_feedback_level(fb, "feedback"));
  TRY_ASSIGN(layout, b.string("interface_layout", 1, storage::kMaxLayout));
  TRY_ASSIGN(s, ctx.db().studies().get_study(id));
  storage::NewCondition nc;
  nc.study_id = s.id;
  nc.name = *name;
  nc.feedback = level;
  if (layout) nc.interface_layout = *layout;
  TRY_ASSIGN(c, ctx.db().studies().create_condition(nc));
  return json_reply(201, {{"condition", condition_json(c)}});
}

HttpResponse patch_condition(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"name", "feedback", "interface_layout"}));
  TRY_ASSIGN(name, b.string("name", 1, storage::kMaxName));
  TRY_ASSIGN(fb, b.string("feedback", 1, 16));
  TRY_ASSIGN(layout, b.string("interface_layout", 1, storage::kMaxLayout));
  TRY_ASSIGN(c, ctx.db().studies().get_condition(id));
  if (name) c.name = *name;
  if (fb) {
    TRY_ASSIGN(level, storage::parse_feedback_level(*fb, "feedback"));
    c.feedback = level;
  }
  if (layout) c.interface_layout = *layout;
  TRY_STATUS(ctx.db().studies().update_condition(c));
  return json_reply(200, {{"condition", condition_json(c)}});
}

HttpResponse assignment_counts(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(s, ctx.db().studies().get_study(id));
  TRY_ASSIGN(counts, ctx.db().studies().assignment_counts(s.id));
  json arr = json::array();
  for (auto [cid, n] : counts) arr.push_back({{"condition_id", cid}, {"participants", n}});
  return json_reply(200, {{"assignments", arr}});
}

HttpResponse list_sessions(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(after, query_int(ctx.req, "after_id", 0, 0, std::numeric_limits<std::int64_t>::max()));
  TRY_ASSIGN(limit, query_int(ctx.req, "limit", 100, 1, 1000));
  TRY_ASSIGN(s, ctx.db().studies().get_study(id));
  TRY_ASSIGN(list, ctx.db().sessions().list_by_study(s.id, after, limit));
  TRY_ASSIGN(people, ctx.db().studies().list_participants(s.id));
  std::map<std::int64_t, const storage::StudyParticipant*> by_user;
  for (const auto& p : people) by_user[p.user_id] = &p;
  json arr = json::array();
  for (const auto& x : list) {
    json j = session_json(x);
    // the participant's crowd platform ids, null when they came without
    const auto it = by_user.find(x.user_id);
    j["platform"] =
        it != by_user.end() ? json(std::string(to_string(it->second->platform))) : json(nullptr);
    j["platform_pid"] = it != by_user.end() ? opt_json(it->second->platform_pid) : json(nullptr);
    j["platform_study_id"] =
        it != by_user.end() ? opt_json(it->second->platform_study_id) : json(nullptr);
    j["platform_session_id"] =
        it != by_user.end() ? opt_json(it->second->platform_session_id) : json(nullptr);
    arr.push_back(j);
  }
  return json_reply(200, {{"sessions", arr}});
}

HttpResponse leaderboard(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(limit, query_int(ctx.req, "limit", 10, 1, 100));
  TRY_ASSIGN(s, ctx.db().studies().get_study(id));
  TRY_ASSIGN(rows, ctx.db().sessions().leaderboard(s.id, limit));
  json arr = json::array();
  const bool researcher = ctx.who->user.role != Role::participant;
  int rank = 0;
  for (auto [uid, score] : rows) {
    json row = {{"rank", ++rank}, {"score", score}, {"you", uid == ctx.who->user.id}};
    if (researcher) row["user_id"] = uid;  // participants see no one else's id
    arr.push_back(row);
  }
  return json_reply(200, {{"leaderboard", arr}});
}

// ---- environments -----------------------------------------------------------------

HttpResponse list_environments(RequestContext& ctx) {
  TRY_ASSIGN(list, ctx.db().environments().list());
  std::map<std::int64_t, EnvironmentSlot> state;
  for (const auto& e : ctx.app.environments.snapshot()) state[e.environment_id] = e;
  json arr = json::array();
  for (const auto& e : list) {
    json j = environment_json(e);
    const auto it = state.find(e.id);
    j["in_pool"] = it != state.end();
    j["busy"] = it != state.end() && (it->second.holder_session_id || it->second.reserved_for_user);
    j["session_id"] = it != state.end() && it->second.holder_session_id
                          ? json(*it->second.holder_session_id)
                          : json(nullptr);
    arr.push_back(j);
  }
  return json_reply(200, {{"environments", arr}});
}

HttpResponse create_environment(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"name", "object_set", "seed"}));
  TRY_ASSIGN(name, b.string("name", 1, storage::kMaxName, true));
  TRY_ASSIGN(set, b.string("object_set", 1, storage::kMaxName));
  TRY_ASSIGN(seed, b.integer("seed", 0, std::numeric_limits<std::int64_t>::max()));
  storage::NewEnvironment ne;
  ne.name = *name;
  if (set) ne.object_set = *set;
  ne.seed = seed.value_or(0);
  ne.created_at_ms = ctx.now_ms();
  // the set must resolve (built-in names or a library set, every library
  // object loading); why an object cannot be used is reported, not refused
  json checked = json::object();
  if (ctx.app.object_services.check_set) {
    Result<ObjectSetCheck> c = ctx.app.object_services.check_set(ctx.db(), ne.object_set);
    if (!c) {
      Error e = c.error();
      if (e.code == "not_found" || e.code == "corrupt") e.code = "invalid_argument";
      if (e.field.empty()) e.field = "object_set";
      return error_reply(e);
    }
    checked = {{"objects", c->objects}, {"problems", c->problems}};
  }
  TRY_ASSIGN(e, ctx.db().environments().create(ne));
  ctx.app.environments.add(e.id);
  ctx.app.dispatch_queue(ctx.db());
  json reply = {{"environment", environment_json(e)}};
  if (!checked.empty()) {
    reply["objects"] = checked["objects"];
    reply["problems"] = checked["problems"];
  }
  return json_reply(201, reply);
}

HttpResponse get_environment(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(e, ctx.db().environments().get(id));
  return json_reply(200, {{"environment", environment_json(e)}});
}

// ---- slots and bookings -----------------------------------------------------------

HttpResponse create_slots(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"start_ms", "duration_s", "count", "interval_s",
                                               "capacity", "environment_id"}));
  TRY_ASSIGN(start, b.integer("start_ms", 0, kMaxTimeMs, true));
  TRY_ASSIGN(duration, b.integer("duration_s", 60, storage::kMaxSlotLengthMs / 1000, true));
  TRY_ASSIGN(count, b.integer("count", 1, kMaxSlotsPerRequest));
  TRY_ASSIGN(interval, b.integer("interval_s", 60, 366LL * 24 * 3600));
  TRY_ASSIGN(capacity, b.integer("capacity", 1, storage::kMaxSlotCapacity));
  TRY_ASSIGN(env, b.integer("environment_id", 1, std::numeric_limits<std::int64_t>::max()));
  const std::int64_t n = count.value_or(1);
  if (n > 1 && !interval)
    return error_reply(400, "missing_field", "interval_s is required when count > 1", "interval_s");
  if (n > 1 && *interval < *duration)
    return error_reply(422, "out_of_range",
                       "interval_s must be >= duration_s (slots may not overlap)", "interval_s");
  if (*start + (n - 1) * interval.value_or(0) * 1000 + *duration * 1000 > kMaxTimeMs)
    return error_reply(422, "out_of_range", "the last slot ends after year 3000", "count");
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(id));
  if (env) {
    TRY_ASSIGN(e, db.environments().get(*env));
    (void)e;
  }
  std::vector<storage::Slot> made;
  auto st = db.transaction([&]() -> Status {
    for (std::int64_t i = 0; i < n; ++i) {
      storage::NewSlot s;
      s.study_id = study.id;
      s.environment_id = env;
      s.start_ms = *start + i * interval.value_or(0) * 1000;
      s.end_ms = s.start_ms + *duration * 1000;
      s.capacity = capacity.value_or(1);
      auto r = db.schedule().create_slot(s);
      if (!r) return r.error();
      made.push_back(*r);
    }
    return ok_status();
  });
  TRY_STATUS(st);
  json arr = json::array();
  for (const auto& s : made) arr.push_back(slot_json(s));
  return json_reply(201, {{"slots", arr}});
}

HttpResponse list_slots(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(from, query_int(ctx.req, "from_ms", 0, 0, kMaxTimeMs));
  TRY_ASSIGN(to, query_int(ctx.req, "to_ms", kMaxTimeMs, 0, kMaxTimeMs));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  TRY_ASSIGN(slots, ctx.db().schedule().list_slots(study.id, from, to));
  json arr = json::array();
  for (const auto& s : slots) {
    json j = slot_json(s);
    json bookings = json::array();
    TRY_ASSIGN(apps, ctx.db().schedule().appointments_of_slot(s.id));
    for (const auto& a : apps)
      bookings.push_back(
          {{"appointment_id", a.id}, {"user_id", a.user_id}, {"booked_at_ms", a.booked_at_ms}});
    j["bookings"] = bookings;
    arr.push_back(j);
  }
  return json_reply(200, {{"slots", arr}});
}

HttpResponse delete_slot(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(s, ctx.db().schedule().get_slot(id));
  TRY_STATUS(ctx.db().schedule().delete_slot(s.id));
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

Status require_active(const storage::Study& s) {
  if (s.status != storage::StudyStatus::active)
    return make_error("conflict", "study " + std::to_string(s.id) + " is not active", "study_id");
  return ok_status();
}

HttpResponse open_slots(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  TRY_STATUS(require_active(study));
  TRY_ASSIGN(slots, ctx.db().schedule().list_slots(study.id, ctx.now_ms(), kMaxTimeMs));
  json arr = json::array();
  for (const auto& s : slots) {
    if (s.booked >= s.capacity || s.end_ms <= ctx.now_ms()) continue;
    json j = slot_json(s);
    j.erase("booked");
    j["free"] = s.capacity - s.booked;
    arr.push_back(j);
  }
  return json_reply(200, {{"slots", arr}});
}

HttpResponse book_slot(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {}));
  (void)b;
  auto& db = ctx.db();
  TRY_ASSIGN(slot, db.schedule().get_slot(id));
  TRY_ASSIGN(study, db.studies().get_study(slot.study_id));
  TRY_STATUS(require_active(study));
  const std::int64_t now = ctx.now_ms();
  if (slot.end_ms <= now)
    return error_reply(409, "conflict", "slot " + std::to_string(slot.id) + " is over", "slot_id");
  const std::int64_t uid = ctx.who->user.id;
  if (!study.repeatable) {
    TRY_ASSIGN(done, db.sessions().count_by_user_in_study(uid, study.id));
    if (done > 0)
      return error_reply(409, "conflict", "this study can be taken part in only once", "study_id");
  }
  // atomic in storage: of concurrent bookers exactly `capacity` win
  auto appt = db.schedule().book_slot(slot.id, uid, now);
  if (!appt) {
    if (appt.error().code == "conflict")
      return error_reply(409, "conflict",
                         "slot " + std::to_string(slot.id) + " is full or already booked by you",
                         "slot_id");
    return error_reply(appt.error());
  }
  // the condition is assigned (balanced) and recorded at the first booking
  TRY_ASSIGN(asg, db.studies().assign_condition_balanced(study.id, uid, now));
  (void)asg;
  return json_reply(201, {{"appointment",
                           {{"id", appt->id},
                            {"slot_id", appt->slot_id},
                            {"booked_at_ms", appt->booked_at_ms},
                            {"start_ms", slot.start_ms},
                            {"end_ms", slot.end_ms}}}});
}

HttpResponse my_appointments(RequestContext& ctx) {
  TRY_ASSIGN(list, ctx.db().schedule().appointments_of_user(ctx.who->user.id));
  json arr = json::array();
  for (const auto& a : list) {
    json j = {{"id", a.id}, {"slot_id", a.slot_id}, {"booked_at_ms", a.booked_at_ms}};
    if (auto s = ctx.db().schedule().get_slot(a.slot_id); s.ok()) {
      j["study_id"] = s->study_id;
      j["start_ms"] = s->start_ms;
      j["end_ms"] = s->end_ms;
    }
    arr.push_back(j);
  }
  return json_reply(200, {{"appointments", arr}});
}

HttpResponse cancel_appointment(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(list, ctx.db().schedule().appointments_of_user(ctx.who->user.id));
  const auto it = std::find_if(list.begin(), list.end(), [&](const auto& a) { return a.id == id; });
  // someone else's appointment looks like a missing one
  if (it == list.end())
    return error_reply(404, "not_found", "appointment " + std::to_string(id) + " does not exist",
                       "id");
  TRY_STATUS(ctx.db().schedule().cancel_appointment(id));
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

// ---- the session window -----------------------------------------------------------

// The active session of the user in the study, if any.
std::optional<storage::ParticipantSession> active_session(storage::Store& db, std::int64_t uid,
                                                          std::int64_t study_id) {
  auto list = db.sessions().list_by_user(uid);
  if (!list) return std::nullopt;
  for (const auto& s : *list)
    if (s.study_id == study_id && s.status == storage::SessionStatus::active) return s;
  return std::nullopt;
}

std::optional<storage::ParticipantSession> last_ended_session(storage::Store& db, std::int64_t uid,
                                                              std::int64_t study_id) {
  auto list = db.sessions().list_by_user(uid);
  if (!list) return std::nullopt;
  std::optional<storage::ParticipantSession> out;
  for (const auto& s : *list)
    if (s.study_id == study_id && s.status != storage::SessionStatus::active &&
        (!out || s.id > out->id))
      out = s;
  return out;
}

// The consent step in the way of entering: a 403 reply naming it, or nullopt.
std::optional<HttpResponse> consent_gate(storage::Store& db, const storage::Study& study,
                                         std::int64_t uid) {
  if (study.consent_text.empty()) return std::nullopt;
  auto p = db.studies().get_participant(study.id, uid);
  if (p.ok() && p->consent == storage::ConsentState::accepted) return std::nullopt;
  if (p.ok() && p->consent == storage::ConsentState::declined)
    return error_reply(403, "consent_declined", "you declined the consent of this study",
                       "study_id");
  return error_reply(403, "consent_required",
                     "accept the study's consent first (POST /api/me/consent)", "study_id");
}

}  // namespace

// When a session must end: its slot's end, else start + session length.
std::int64_t session_deadline(storage::Store& db, const storage::ParticipantSession& s,
                              const storage::Study& study) {
  if (s.slot_id) {
    if (auto slot = db.schedule().get_slot(*s.slot_id); slot.ok()) return slot->end_ms;
  }
  return s.started_at_ms + study.session_length_s * 1000;
}

// Ends a session with a completion code (the live part's when it has one,
// else `code`, else a new one); frees its environment.
Result<storage::ParticipantSession> finish_session(App::Impl& app, storage::Store& db,
                                                   const storage::ParticipantSession& s,
                                                   std::int64_t now, storage::SessionStatus how,
                                                   std::optional<std::string> code) {
  if (app.live_session_ender) {
    if (auto live = app.live_session_ender(s.id, how == storage::SessionStatus::aborted))
      code = std::move(live);
  }
  if (!code) code = random_code(10);
  if (auto st = db.sessions().end(s.id, now, how, *code); !st) {
    if (st.error().code != "conflict") return st.error();  // ended meanwhile: keep its code
  }
  auto ended = db.sessions().get(s.id);
  if (!ended) return ended.error();
  if (s.link_id && ended->completion_code)
    (void)db.schedule().set_link_completion_code(*s.link_id, *ended->completion_code);
  // free the environment only if this session still holds it (a late second
  // end must not take it from the next participant)
  if (app.environments.held_by(s.id) == s.environment_id)
    app.release_environment(db, s.environment_id);
  return ended;
}

namespace {

HttpResponse my_session_state(RequestContext& ctx) {
  TRY_ASSIGN(sid_q, query_int(ctx.req, "study_id", 0, 1, std::numeric_limits<std::int64_t>::max()));
  if (sid_q == 0) return error_reply(400, "missing_field", "study_id is required", "study_id");
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(sid_q));
  const std::int64_t now = ctx.now_ms();
  const std::int64_t uid = ctx.who->user.id;

  // an active session: still inside its window, or ended now by the rule
  if (auto s = active_session(db, uid, study.id)) {
    const std::int64_t deadline = session_deadline(db, *s, study);
    if (now < deadline) {
      return json_reply(200, {{"state", "active"},
                              {"session", session_json(*s)},
                              {"seconds_remaining", (deadline - now + 999) / 1000}});
    }
    TRY_ASSIGN(ended, finish_session(ctx.app, db, *s, now, storage::SessionStatus::completed));
    return json_reply(200, {{"state", "ended"},
                            {"session", session_json(ended)},
                            {"completion_code", opt_json(ended.completion_code)}});
  }
  if (auto env = ctx.app.environments.reserved_for(uid)) {
    return json_reply(200, {{"state", "enter"}, {"environment_id", *env}, {"via", "queue"}});
  }
  TRY_ASSIGN(apps, db.schedule().appointments_of_user(uid));
  std::optional<storage::Slot> current, next, past;
  for (const auto& a : apps) {
    auto slot = db.schedule().get_slot(a.slot_id);
    if (!slot || slot->study_id != study.id) continue;
    if (slot->start_ms <= now && now < slot->end_ms)
      current = *slot;
    else if (slot->start_ms > now && (!next || slot->start_ms < next->start_ms))
      next = *slot;
    else if (slot->end_ms <= now && (!past || slot->end_ms > past->end_ms))
      past = *slot;
  }
  if (current) {
    // a slot whose session already ended stays ended
    auto last = last_ended_session(db, uid, study.id);
    if (!(last && last->slot_id && *last->slot_id == current->id))
      return json_reply(200, {{"state", "enter"},
                              {"slot", slot_json(*current)},
                              {"via", "slot"},
                              {"seconds_remaining", (current->end_ms - now + 999) / 1000}});
  }
  if (next)
    return json_reply(200, {{"state", "wait"},
                            {"slot", slot_json(*next)},
                            {"seconds_until_start", (next->start_ms - now + 999) / 1000}});
  if (!study.repeatable && !current && !past) {
    // a one-time participant (link, queue) whose session is over: the end
    // page with the completion code, not the queue again
    if (auto last = last_ended_session(db, uid, study.id))
      return json_reply(200, {{"state", "ended"},
                              {"session", session_json(*last)},
                              {"completion_code", opt_json(last->completion_code)}});
  }
  if (current || past) {
    auto last = last_ended_session(db, uid, study.id);
    json j = {{"state", "ended"}};
    if (last) {
      j["session"] = session_json(*last);
      j["completion_code"] = opt_json(last->completion_code);
    }
    return json_reply(200, j);
  }
  return json_reply(200, {{"state", "none"}});
}

// The state with the screening and the way out: `consent` (state and text)
// while the study asks for consent and the session has not started, and
// `completion_redirect` (filled in) when the session is over and the study
// has a redirect.
HttpResponse my_session(RequestContext& ctx) {
  HttpResponse r = my_session_state(ctx);
  if (r.status != 200) return r;
  json j = json::parse(r.body, nullptr, false);
  if (!j.is_object()) return r;
  auto& db = ctx.db();
  TRY_ASSIGN(sid, query_int(ctx.req, "study_id", 0, 1, std::numeric_limits<std::int64_t>::max()));
  TRY_ASSIGN(study, db.studies().get_study(sid));
  const std::int64_t uid = ctx.who->user.id;
  const std::string state = j.value("state", "");
  if (!study.consent_text.empty() && state != "active" && state != "ended") {
    auto p = db.studies().get_participant(study.id, uid);
    const auto consent = p.ok() ? p->consent : storage::ConsentState::pending;
    j["consent"] = {{"state", std::string(storage::to_string(consent))},
                    {"text", study.consent_text}};
  }
  if (state == "ended" && j.contains("completion_code") && j["completion_code"].is_string())
    j["completion_redirect"] =
        opt_json(completion_redirect_for(db, study, uid, j["completion_code"].get<std::string>()));
  return json_reply(200, j);
}

HttpResponse enter_study(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {}));
  (void)b;
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(id));
  TRY_STATUS(require_active(study));
  const std::int64_t now = ctx.now_ms();
  const std::int64_t uid = ctx.who->user.id;

  if (auto s = active_session(db, uid, study.id)) {
    const std::int64_t deadline = session_deadline(db, *s, study);
    if (now < deadline)
      return json_reply(200, {{"session", session_json(*s)},
                              {"seconds_remaining", (deadline - now + 999) / 1000}});
    TRY_ASSIGN(ended, finish_session(ctx.app, db, *s, now, storage::SessionStatus::completed));
    (void)ended;
  }
  if (auto refused = consent_gate(db, study, uid)) return *refused;
  if (!study.repeatable) {
    TRY_ASSIGN(done, db.sessions().count_by_user_in_study(uid, study.id));
    if (done > 0)
      return error_reply(409, "conflict", "this study can be taken part in only once", "study_id");
  }

  // the way in: the current slot, or an environment handed over by the queue
  std::optional<std::int64_t> env, slot_id;
  std::int64_t deadline = now + study.session_length_s * 1000;
  auto cur = db.schedule().current_appointment(study.id, uid, now);
  if (cur.ok()) {
    const storage::Slot& slot = cur->second;
    slot_id = slot.id;
    deadline = slot.end_ms;
    if (slot.environment_id) {
      env = slot.environment_id;
    } else {
      env = ctx.app.environments.first_free();
    }
    if (env && !ctx.app.environments.reserve(*env, uid, now) &&
        ctx.app.environments.reserved_for(uid) != env)
      env.reset();
    if (!env)
      return error_reply(409, "conflict", "no free environment right now; try again shortly",
                         "environment_id");
  } else if (cur.error().code != "not_found") {
    return error_reply(cur.error());
  } else if (auto r = ctx.app.environments.reserved_for(uid)) {
    env = r;
  } else {
    // outside any slot: say how long to wait
    TRY_ASSIGN(apps, db.schedule().appointments_of_user(uid));
    std::optional<std::int64_t> next_start;
    for (const auto& a : apps) {
      auto s = db.schedule().get_slot(a.slot_id);
      if (s.ok() && s->study_id == study.id && s->start_ms > now &&
          (!next_start || s->start_ms < *next_start))
        next_start = s->start_ms;
    }
    json err = {{"code", "outside_slot"},
                {"message", next_start ? "your slot has not started yet"
                                       : "you have no slot now; book one or join the queue"},
                {"field", "study_id"}};
    json body = {{"error", err}};
    if (next_start) body["seconds_until_start"] = (*next_start - now + 999) / 1000;
    return json_reply(403, body);
  }

  // the condition, balanced and recorded at assignment (idempotent)
  auto asg = db.studies().assign_condition_balanced(study.id, uid, now);
  if (!asg) {
    ctx.app.environments.release(*env);
    return error_reply(asg.error());
  }
  storage::NewParticipantSession ns;
  ns.user_id = uid;
  ns.study_id = study.id;
  ns.condition_id = asg->condition_id;
  ns.environment_id = *env;
  ns.slot_id = slot_id;
  ns.started_at_ms = now;
  if (ctx.who->user.anonymous) {
    if (auto links = db.schedule().list_links(study.id); links.ok())
      for (const auto& l : *links)
        if (l.user_id && *l.user_id == uid) ns.link_id = l.id;
  }
  auto s = db.sessions().start(ns);
  if (!s) {
    ctx.app.environments.release(*env);
    return error_reply(s.error());
  }
  ctx.app.environments.acquire(*env, s->id, uid);
  TRY_ASSIGN(cond, db.studies().get_condition(asg->condition_id));
  return json_reply(201, {{"session", session_json(*s)},
                          {"condition", condition_json(cond)},
                          {"seconds_remaining", (deadline - now + 999) / 1000}});
}

HttpResponse finish_my_session(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"study_id"}));
  TRY_ASSIGN(sid, b.integer("study_id", 1, std::numeric_limits<std::int64_t>::max(), true));
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(*sid));
  const std::int64_t uid = ctx.who->user.id;
  if (auto s = active_session(db, uid, study.id)) {
    TRY_ASSIGN(ended,
               finish_session(ctx.app, db, *s, ctx.now_ms(), storage::SessionStatus::completed));
    return json_reply(
        200, {{"session", session_json(ended)},
              {"completion_code", opt_json(ended.completion_code)},
              {"completion_redirect", opt_json(completion_redirect_for(
                                          db, study, uid, ended.completion_code.value_or("")))}});
  }
  if (auto last = last_ended_session(db, uid, study.id))
    return json_reply(
        200, {{"session", session_json(*last)},
              {"completion_code", opt_json(last->completion_code)},
              {"completion_redirect", opt_json(completion_redirect_for(
                                          db, study, uid, last->completion_code.value_or("")))}});
  return error_reply(404, "not_found", "you have no session in this study", "study_id");
}

HttpResponse end_session_by_researcher(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {}));
  (void)b;
  auto& db = ctx.db();
  TRY_ASSIGN(s, db.sessions().get(id));
  if (s.status != storage::SessionStatus::active)
    return error_reply(409, "conflict", "session " + std::to_string(id) + " already ended", "id");
  TRY_ASSIGN(ended, finish_session(ctx.app, db, s, ctx.now_ms(), storage::SessionStatus::aborted));
  return json_reply(200, {{"session", session_json(ended)}});
}

// ---- walk-in queue ----------------------------------------------------------------

json queue_status(RequestContext& ctx, const storage::QueueEntry& e, const storage::Study& study) {
  json j = {{"entry_id", e.id},
            {"study_id", e.study_id},
            {"status", std::string(storage::to_string(e.status))},
            {"joined_at_ms", e.joined_at_ms}};
  if (e.status == storage::QueueStatus::waiting) {
    auto pos = ctx.db().schedule().queue_position(e.id);
    const std::int64_t ahead = pos.ok() ? *pos : 0;
    const std::int64_t envs =
        std::max<std::int64_t>(1, static_cast<std::int64_t>(ctx.app.environments.size()));
    j["position"] = ahead + 1;  // 1 = next
    // a session length per round of environments
    j["estimated_wait_s"] = study.session_length_s * (ahead + 1) / envs;
  } else if (e.status == storage::QueueStatus::assigned) {
    j["environment_id"] = e.environment_id ? json(*e.environment_id) : json(nullptr);
    j["position"] = 0;
    j["estimated_wait_s"] = 0;
  }
  return j;
}

HttpResponse join_queue(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {}));
  (void)b;
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(id));
  TRY_STATUS(require_active(study));
  const std::int64_t uid = ctx.who->user.id;
  if (auto refused = consent_gate(db, study, uid)) return *refused;
  if (!study.repeatable) {
    TRY_ASSIGN(done, db.sessions().count_by_user_in_study(uid, study.id));
    if (done > 0)
      return error_reply(409, "conflict", "this study can be taken part in only once", "study_id");
  }
  auto e = db.schedule().join_queue(study.id, uid, ctx.now_ms());
  if (!e) {
    if (e.error().code == "conflict")
      return error_reply(409, "conflict", "you are already waiting in this study's queue",
                         "study_id");
    return error_reply(e.error());
  }
  TRY_ASSIGN(asg, db.studies().assign_condition_balanced(study.id, uid, ctx.now_ms()));
  (void)asg;
  ctx.app.queue_touch(uid, e->id);
  ctx.app.dispatch_queue(db);
  TRY_ASSIGN(fresh, db.schedule().get_queue_entry(e->id));
  return json_reply(201, {{"queue", queue_status(ctx, fresh, study)}});
}

Result<storage::QueueEntry> own_entry(RequestContext& ctx) {
  auto id = ctx.id("id");
  if (!id) return id.error();
  auto e = ctx.db().schedule().get_queue_entry(*id);
  if (!e || e->user_id != ctx.who->user.id)
    return make_error("not_found", "queue entry " + std::to_string(*id) + " does not exist", "id");
  return e;
}

HttpResponse get_queue_entry(RequestContext& ctx) {
  // a poll keeps the entry alive (AppConfig::queue_liveness_s)
  if (auto own = own_entry(ctx); own.ok() && (own->status == storage::QueueStatus::waiting ||
                                              own->status == storage::QueueStatus::assigned))
    ctx.app.queue_touch(own->user_id, own->id);
  ctx.app.dispatch_queue(ctx.db());
  TRY_ASSIGN(e, own_entry(ctx));
  TRY_ASSIGN(study, ctx.db().studies().get_study(e.study_id));
  return json_reply(200, {{"queue", queue_status(ctx, e, study)}});
}

HttpResponse leave_queue(RequestContext& ctx) {
  TRY_ASSIGN(e, own_entry(ctx));
  TRY_STATUS(ctx.db().schedule().leave_queue(e.id, ctx.now_ms()));
  ctx.app.queue_forget(e.user_id);
  // a handed-over environment not yet entered goes to the next in line
  if (e.status == storage::QueueStatus::assigned && e.environment_id &&
      ctx.app.environments.reserved_for(ctx.who->user.id) == e.environment_id) {
    ctx.app.environments.release(*e.environment_id);
    ctx.app.dispatch_queue(ctx.db());
  }
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

HttpResponse study_queue(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  TRY_ASSIGN(list, ctx.db().schedule().waiting_entries(study.id));
  json arr = json::array();
  std::int64_t pos = 0;
  for (const auto& e : list)
    arr.push_back({{"entry_id", e.id},
                   {"user_id", e.user_id},
                   {"joined_at_ms", e.joined_at_ms},
                   {"position", ++pos}});
  return json_reply(200, {{"waiting", arr},
                          {"environments", ctx.app.environments.size()},
                          {"environments_free", ctx.app.environments.free_count()}});
}

// ---- one-time participant links ---------------------------------------------------

HttpResponse create_links(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"count", "expires_in_s"}));
  TRY_ASSIGN(count, b.integer("count", 1, kMaxLinksPerRequest, true));
  TRY_ASSIGN(ttl, b.integer("expires_in_s", 60, 366LL * 24 * 3600));
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(id));
  if (!study.anonymous_allowed)
    return error_reply(409, "conflict", "study does not allow anonymous participants",
                       "anonymous_allowed");
  const std::int64_t now = ctx.now_ms();
  std::optional<std::int64_t> expires;
  if (ttl) expires = now + *ttl * 1000;
  json arr = json::array();
  // tokens are shown once, here; only their digests are stored
  auto st = db.transaction([&]() -> Status {
    for (std::int64_t i = 0; i < *count; ++i) {
      const std::string token = random_token(32);
      auto l = db.schedule().create_link(study.id, token_digest(token), now, expires);
      if (!l) return l.error();
      arr.push_back({{"link_id", l->id}, {"token", token}, {"path", "/p/" + token}});
    }
    return ok_status();
  });
  TRY_STATUS(st);
  return json_reply(201,
                    {{"links", arr}, {"expires_at_ms", expires ? json(*expires) : json(nullptr)}});
}

HttpResponse list_links(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  TRY_ASSIGN(list, ctx.db().schedule().list_links(study.id));
  json arr = json::array();
  for (const auto& l : list)
    arr.push_back({{"link_id", l.id},
                   {"created_at_ms", l.created_at_ms},
                   {"expires_at_ms", l.expires_at_ms ? json(*l.expires_at_ms) : json(nullptr)},
                   {"used_at_ms", l.used_at_ms ? json(*l.used_at_ms) : json(nullptr)},
                   {"user_id", l.user_id ? json(*l.user_id) : json(nullptr)},
                   {"completion_code", opt_json(l.completion_code)}});
  return json_reply(200, {{"links", arr}});
}

// The study of the used link with this token hash when `user_id` claimed it
// (one look over the links of the studies the user is assigned in).
std::optional<std::int64_t> link_owned_by(storage::Store& db, const std::string& token_hash,
                                          std::int64_t user_id) {
  auto studies = db.studies().list_studies();
  if (!studies) return std::nullopt;
  for (const auto& st : *studies) {
    if (!db.studies().get_assignment(st.id, user_id).ok()) continue;
    auto links = db.schedule().list_links(st.id);
    if (!links) continue;
    for (const auto& l : *links)
      if (l.user_id && *l.user_id == user_id && l.token_hash == token_hash) return st.id;
  }
  return std::nullopt;
}

HttpResponse see_other_participant_page(std::int64_t study_id) {
  HttpResponse res;
  res.status = 303;
  res.content_type.clear();
  res.set_header("Location", "/participant.html?study_id=" + std::to_string(study_id));
  res.set_header("Cache-Control", "no-store");
  res.set_header("Referrer-Policy", "no-referrer");
  return res;
}

// ---- crowd platforms ------------------------------------------------------------
// A participant link (one-time /p/<token> or the study's open /s/<token>)
// carries the recruiting platform's ids as URL parameters; which ones is
// the study's `platform` (docs/api.md "Crowd platforms").

constexpr const char* kMturkPreview = "ASSIGNMENT_ID_NOT_AVAILABLE";

struct PlatformIds {
  std::optional<std::string> pid, study, session;
  bool mturk_preview = false;  // MTurk's preview of a HIT not yet accepted
};

struct PlatformParams {
  const char* pid;
  const char* study;
  const char* session;
};

std::optional<PlatformParams> platform_params(storage::CrowdPlatform p) {
  switch (p) {
    case storage::CrowdPlatform::prolific:
      return PlatformParams{"PROLIFIC_PID", "STUDY_ID", "SESSION_ID"};
    case storage::CrowdPlatform::mturk:
      return PlatformParams{"workerId", "hitId", "assignmentId"};
    case storage::CrowdPlatform::generic:
      return PlatformParams{"pid", nullptr, nullptr};
    case storage::CrowdPlatform::none:
      break;
  }
  return std::nullopt;
}

std::string platform_name(storage::CrowdPlatform p) {
  switch (p) {
    case storage::CrowdPlatform::prolific:
      return "Prolific";
    case storage::CrowdPlatform::mturk:
      return "Mechanical Turk";
    default:
      return "the recruiting site";
  }
}

// Reads the study platform's parameters from the query; invalid_argument
// naming the parameter when one is empty, too long or has other characters.
Result<PlatformIds> read_platform_ids(const HttpRequest& req, storage::CrowdPlatform platform) {
  PlatformIds ids;
  auto names = platform_params(platform);
  if (!names) return ids;
  const auto read = [&](const char* name, std::optional<std::string>& out) -> Status {
    if (!name) return ok_status();
    auto v = req.query_param(name);
    if (!v) return ok_status();
    if (auto st = storage::check_platform_id(name, *v); !st) return st;
    out = std::move(*v);
    return ok_status();
  };
  if (platform == storage::CrowdPlatform::mturk &&
      req.query_param("assignmentId") == kMturkPreview) {
    ids.mturk_preview = true;
    return ids;
  }
  if (auto st = read(names->pid, ids.pid); !st) return st.error();
  if (auto st = read(names->study, ids.study); !st) return st.error();
  if (auto st = read(names->session, ids.session); !st) return st.error();
  return ids;
}

std::string url_encode(std::string_view s) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if ((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' ||
        c == '_' || c == '.' || c == '~') {
      out.push_back(c);
    } else {
      out.push_back('%');
      out.push_back(kHex[u >> 4]);
      out.push_back(kHex[u & 15]);
    }
  }
  return out;
}

}  // namespace

// The study's completion redirect with {code}, {pid}, {study_id} and
// {session_id} (the platform's ids) filled in, URL-encoded; nullopt when
// the study has none.
std::optional<std::string> completion_redirect_for(storage::Store& db, const storage::Study& study,
                                                   std::int64_t user_id, const std::string& code) {
  if (study.completion_redirect.empty() || code.empty()) return std::nullopt;
  std::optional<storage::StudyParticipant> p;
  if (auto r = db.studies().get_participant(study.id, user_id); r.ok()) p = *r;
  const std::pair<const char*, std::string> fields[] = {
      {"{code}", code},
      {"{pid}", p ? p->platform_pid.value_or("") : ""},
      {"{study_id}", p ? p->platform_study_id.value_or("") : ""},
      {"{session_id}", p ? p->platform_session_id.value_or("") : ""}};
  std::string out = study.completion_redirect;
  for (const auto& [key, value] : fields) {
    const std::string enc = url_encode(value);
    for (std::size_t at = out.find(key); at != std::string::npos;
         at = out.find(key, at + enc.size()))
      out.replace(at, std::string_view(key).size(), enc);
  }
  return out;
}

namespace {

// Signs `user_id` in (a new login session and its cookie) and sends the
// browser to the study's participant page (303) or, for the JSON route,
// answers 201 with the CSRF token.
HttpResponse sign_in_participant(RequestContext& ctx, const storage::User& u, std::int64_t study_id,
                                 bool redirect) {
  auto& db = ctx.db();
  const std::int64_t now = ctx.now_ms();
  const std::string session_token = random_token(32);
  const std::string csrf = csrf_token_for(session_token);
  storage::AuthSession s;
  s.token_hash = token_digest(session_token);
  s.user_id = u.id;
  s.created_at_ms = now;
  s.expires_at_ms = now + ctx.app.config.session_ttl_s * 1000;
  s.csrf_secret = token_digest(csrf);
  TRY_STATUS(db.auth().create_session(s));
  HttpResponse res;
  if (redirect) {
    res = see_other_participant_page(study_id);
  } else {
    res = json_reply(201, {{"user", user_json(u)},
                           {"csrf_token", csrf},
                           {"study_id", study_id},
                           {"expires_at_ms", s.expires_at_ms}});
  }
  res.headers.emplace_back(
      "Set-Cookie",
      ctx.app.session_cookie(session_token, ctx.app.config.session_ttl_s, ctx.req.tls));
  return res;
}

HttpResponse mturk_preview_page(const storage::Study& study) {
  return html_message_page(
      200, "Preview: " + study.name,
      study.description.empty()
          ? "In this task you drive a simulated robot in your browser and pick up objects."
          : study.description,
      "This is a preview. Accept the HIT to start the task; the robot lab opens then.");
}

HttpResponse bad_platform_param(const Error& e, bool redirect) {
  if (!redirect) return error_reply(e);
  return html_message_page(400, "This link is damaged",
                           "The link's parameter " + e.field +
                               " is not a valid id (letters, digits and . _ ~ : @ - only, "
                               "at most " +
                               std::to_string(storage::kMaxPlatformId) + " characters).",
                           "Open the study again from the site where you found it. If that "
                           "does not help, contact the researcher.");
}

// A platform id that already has a participant in the study, per the
// study's repeat rule: the browser that owns it goes back to its page; else
// resume signs this browser in as that participant (their session or end
// page with the completion code), refuse answers a readable refusal, allow
// resumes an unfinished participation or starts a new one (the caller
// does that when this returns nullopt).
std::optional<HttpResponse> returning_participant(RequestContext& ctx, const storage::Study& study,
                                                  const storage::StudyParticipant& prev,
                                                  bool redirect) {
  auto& db = ctx.db();
  if (ctx.who && ctx.who->user.id == prev.user_id) {
    if (redirect) return see_other_participant_page(study.id);
    return error_reply(409, "conflict", "you are already signed in to this study", "token");
  }
  const auto resume = [&]() -> HttpResponse {
    auto u = db.users().get(prev.user_id);
    if (!u) return error_reply(u.error());
    return sign_in_participant(ctx, *u, study.id, redirect);
  };
  switch (study.repeat_rule) {
    case storage::RepeatRule::resume:
      return resume();
    case storage::RepeatRule::refuse:
      if (!redirect)
        return error_reply(409, "already_participated",
                           "this platform id has already taken part in the study", "platform_pid");
      return html_message_page(
          409, "You have already taken part",
          "Your " + platform_name(study.platform) + " ID " + prev.platform_pid.value_or("") +
              " has already started this study, and each participant takes part once.",
          "If your session was interrupted, open the study again in the same browser where you "
          "started it: it takes you back to your session or to your completion code. Otherwise, "
          "please return the study on " +
              platform_name(study.platform) + ".");
    case storage::RepeatRule::allow: {
      // a participation not finished yet is resumed, never doubled
      auto done = db.sessions().count_by_user_in_study(prev.user_id, study.id);
      if (!done || *done == 0 || active_session(db, prev.user_id, study.id)) return resume();
      return std::nullopt;
    }
  }
  return resume();
}

// Creates the anonymous participant of a platform id (or of a one-time
// link without ids): the user, its participant record (`attempt`, 0 = next
// free attempt), the link's claim and the balanced condition, in one
// transaction. `link_id` is an already claimed link of the same transaction.
Result<storage::User> create_participant(RequestContext& ctx, const storage::Study& study,
                                         const PlatformIds& ids, std::int64_t attempt,
                                         std::optional<std::int64_t> link_id) {
  auto& db = ctx.db();
  const std::int64_t now = ctx.now_ms();
  storage::NewUser nu;
  nu.username = "anon-" + random_code(12);
  nu.role = Role::participant;
  nu.anonymous = true;
  nu.created_at_ms = now;
  auto u = db.users().create(nu);
  if (!u) return u.error();
  if (link_id)
    if (auto st = db.schedule().set_link_user(*link_id, u->id); !st) return st.error();
  storage::StudyParticipant p;
  p.study_id = study.id;
  p.user_id = u->id;
  p.platform = ids.pid ? study.platform : storage::CrowdPlatform::none;
  p.platform_pid = ids.pid;
  p.platform_study_id = ids.study;
  p.platform_session_id = ids.session;
  p.attempt = ids.pid ? attempt : 1;
  p.created_at_ms = now;
  if (auto r = db.studies().add_participant(p); !r) {
    if (r.error().code == "conflict")
      return make_error("pid_taken", "this platform id joined the study at the same moment",
                        "platform_pid");
    return r.error();
  }
  if (auto a = db.studies().assign_condition_balanced(study.id, u->id, now); !a) return a.error();
  return u;
}

HttpResponse study_not_open(bool redirect, const std::string& what) {
  if (redirect)
    return html_message_page(409, "This study is not open",
                             "The study this link belongs to is not taking participants now.",
                             "Please contact the researcher who sent you the link.");
  return error_reply(409, "conflict", what, "token");
}

// Claims a link (atomic, single use), creates the anonymous participant and
// signs them in. On success returns the reply with the session cookie. A
// platform id the study already knows is handled by the repeat rule without
// using up the link; an MTurk preview shows the preview page.
HttpResponse claim_link_and_sign_in(RequestContext& ctx, const std::string& token, bool redirect) {
  if (token.empty() || token.size() > 128)
    return error_reply(404, "not_found", "participant link unknown or expired", "token");
  auto& db = ctx.db();
  const std::string hash = token_digest(token);
  const std::int64_t now = ctx.now_ms();
  // re-opening a used link in the browser that claimed it: back to the
  // participant page, which resumes the session or shows its end page
  if (redirect && ctx.who) {
    if (auto study_id = link_owned_by(db, hash, ctx.who->user.id))
      return see_other_participant_page(*study_id);
  }
  // a platform id under the allow rule whose participation is over takes
  // its next attempt; a concurrent first visit of the same id (pid_taken)
  // is seen as returning on the next round
  bool new_attempt = false;
  for (int round = 0; round < 3; ++round) {
    storage::Study study;
    std::optional<storage::StudyParticipant> returning;
    storage::User user;
    bool preview = false;
    // the claim is rolled back when the link turns out not to be needed (a
    // returning platform id, a preview, bad parameters)
    auto st = db.transaction([&]() -> Status {
      auto link = db.schedule().claim_link(hash, std::nullopt, now);
      if (!link) return link.error();
      auto s = db.studies().get_study(link->study_id);
      if (!s) return s.error();
      study = *s;
      if (!study.anonymous_allowed || study.status != storage::StudyStatus::active)
        return make_error("study_closed", "study is not open to anonymous participants", "token");
      auto ids = read_platform_ids(ctx.req, study.platform);
      if (!ids) return ids.error();
      if (ids->mturk_preview) {
        preview = true;
        return make_error("preview", "MTurk preview");
      }
      if (ids->pid && !new_attempt) {
        if (auto prev = db.studies().find_platform_participant(study.id, *ids->pid); prev.ok()) {
          returning = *prev;
          return make_error("returning", "platform id already in the study");
        }
      }
      auto u = create_participant(ctx, study, *ids, new_attempt ? 0 : 1, link->id);
      if (!u) return u.error();
      user = *u;
      return ok_status();
    });
    if (st) return sign_in_participant(ctx, user, study.id, redirect);
    const Error& e = st.error();
    if (preview) return mturk_preview_page(study);
    if (returning) {
      if (auto r = returning_participant(ctx, study, *returning, redirect)) return *r;
      new_attempt = true;
      continue;
    }
    if (e.code == "pid_taken") continue;
    if (e.code == "study_closed") return study_not_open(redirect, e.message);
    if (e.code == "invalid_argument") return bad_platform_param(e, redirect);
    if (e.code == "not_found") {
      if (redirect)
        return html_message_page(
            404, "This link does not work", "This participant link is unknown or has expired.",
            "Check that you opened the whole link (copy it again from the message you were "
            "sent). If it still does not work, contact the researcher who sent it to you.");
      return error_reply(404, "not_found", "participant link unknown or expired", "token");
    }
    if (e.code == "conflict") {
      if (redirect)
        return html_message_page(
            409, "This link was already used",
            "Each participant link works once, in the browser where it was first opened, and "
            "this one has been opened before.",
            "If you opened it earlier, open it again in that same browser (and the same "
            "profile, not a private window): it takes you back to your session or to your "
            "completion code. Otherwise, contact the researcher who sent it to you for a new "
            "link.");
      return error_reply(409, "conflict", "participant link was already used", "token");
    }
    return error_reply(e);
  }
  return error_reply(503, "busy", "participants with this platform id joined at the same moment",
                     "platform_pid");
}

// The study's open link /s/<token>: a participant per platform id (which
// the link must carry), through the same repeat rule; they then enter like
// every link participant (slot or walk-in queue, one environment each).
HttpResponse open_study_link(RequestContext& ctx) {
  const std::string& token = ctx.params.at("token");
  auto& db = ctx.db();
  auto found = db.studies().find_study_by_open_token(token);
  if (!found) {
    if (found.error().code != "not_found") return error_reply(found.error());
    return html_message_page(
        404, "This link does not work", "This study link is unknown or no longer open.",
        "Check that you opened the whole link. If it still does not work, contact the researcher.");
  }
  const storage::Study study = *found;
  if (!study.anonymous_allowed || study.status != storage::StudyStatus::active ||
      study.platform == storage::CrowdPlatform::none)
    return study_not_open(true, "study is not open");
  auto ids = read_platform_ids(ctx.req, study.platform);
  if (!ids) return bad_platform_param(ids.error(), true);
  if (ids->mturk_preview) return mturk_preview_page(study);
  if (!ids->pid) {
    const auto names = platform_params(study.platform);
    return html_message_page(400, "Your participant ID is missing",
                             "This study link needs your " + platform_name(study.platform) +
                                 " ID (the link parameter " + names->pid +
                                 "), and it is not in "
                                 "the link you opened.",
                             "Open the study from " + platform_name(study.platform) +
                                 " again: the site adds your ID to the link. If it still "
                                 "does not work, contact the researcher.");
  }
  bool new_attempt = false;
  for (int round = 0; round < 3; ++round) {
    if (!new_attempt) {
      if (auto prev = db.studies().find_platform_participant(study.id, *ids->pid); prev.ok()) {
        if (auto r = returning_participant(ctx, study, *prev, true)) return *r;
        new_attempt = true;
      } else if (prev.error().code != "not_found") {
        return error_reply(prev.error());
      }
    }
    storage::User user;
    auto st = db.transaction([&]() -> Status {
      auto u = create_participant(ctx, study, *ids, new_attempt ? 0 : 1, std::nullopt);
      if (!u) return u.error();
      user = *u;
      return ok_status();
    });
    if (st) return sign_in_participant(ctx, user, study.id, true);
    if (st.error().code != "pid_taken") return error_reply(st.error());
    new_attempt = false;  // someone else created it meanwhile: returning now
  }
  return error_reply(503, "busy", "participants with this platform id joined at the same moment",
                     "platform_pid");
}

// Creates (or replaces) the study's open link token; DELETE removes it.
HttpResponse create_open_link(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {}));
  (void)b;
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(id));
  if (!study.anonymous_allowed)
    return error_reply(409, "conflict", "study does not allow anonymous participants",
                       "anonymous_allowed");
  if (study.platform == storage::CrowdPlatform::none)
    return error_reply(409, "conflict",
                       "set the study's crowd platform first (the open link reads its ids)",
                       "platform");
  study.open_token = random_token(24);
  TRY_STATUS(db.studies().update_study(study));
  return json_reply(201, {{"open_path", "/s/" + *study.open_token}});
}

HttpResponse delete_open_link(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(id));
  study.open_token.reset();
  TRY_STATUS(db.studies().update_study(study));
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

// The participant records of a study (platform ids, consent), for the
// researcher pages.
HttpResponse list_study_participants(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  TRY_ASSIGN(list, ctx.db().studies().list_participants(study.id));
  json arr = json::array();
  for (const auto& p : list) arr.push_back(participant_json(p));
  return json_reply(200, {{"participants", arr}});
}

// ---- screening: consent and the browser's throughput probe ----------------------

HttpResponse record_consent(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"study_id", "accept"}));
  TRY_ASSIGN(sid, b.integer("study_id", 1, std::numeric_limits<std::int64_t>::max(), true));
  TRY_ASSIGN(accept, b.boolean("accept", true));
  auto& db = ctx.db();
  TRY_ASSIGN(study, db.studies().get_study(*sid));
  const std::int64_t uid = ctx.who->user.id;
  const auto want = *accept ? storage::ConsentState::accepted : storage::ConsentState::declined;
  if (auto p = db.studies().get_participant(study.id, uid); p.ok()) {
    if (p->consent == want) return json_reply(200, {{"consent", std::string(to_string(want))}});
    if (p->consent != storage::ConsentState::pending)
      return error_reply(
          409, "conflict",
          "you already " + std::string(to_string(p->consent)) + " the consent of this study",
          "accept");
  } else if (p.error().code != "not_found") {
    return error_reply(p.error());
  }
  if (active_session(db, uid, study.id))
    return error_reply(409, "conflict", "your session has already started", "accept");
  TRY_STATUS(db.studies().set_consent(study.id, uid, want, ctx.now_ms()));
  return json_reply(200, {{"consent", std::string(to_string(want))}});
}

// GET /api/probe?bytes=N: N (1..kMaxProbeBytes) incompressible bytes the
// participant page times to estimate its throughput.
constexpr std::int64_t kMaxProbeBytes = 1 << 20;

HttpResponse throughput_probe(RequestContext& ctx) {
  TRY_ASSIGN(n, query_int(ctx.req, "bytes", 256 * 1024, 1, kMaxProbeBytes));
  HttpResponse r;
  r.content_type = "application/octet-stream";
  r.body.resize(static_cast<std::size_t>(n));
  std::uint64_t x = 0x9E3779B97F4A7C15ULL ^ static_cast<std::uint64_t>(ctx.now_ms());
  for (auto& c : r.body) {  // xorshift64: not compressible by a proxy
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    c = static_cast<char>(x & 0xff);
  }
  r.set_header("Cache-Control", "no-store");
  return r;
}

HttpResponse open_link(RequestContext& ctx) {
  return claim_link_and_sign_in(ctx, ctx.params.at("token"), true);
}

HttpResponse enter_with_token(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"token"}));
  TRY_ASSIGN(token, b.string("token", 1, 128, true));
  return claim_link_and_sign_in(ctx, *token, false);
}

// ---- exports ------------------------------------------------------------------------

HttpResponse download(std::string body, std::string type, const std::string& filename) {
  HttpResponse r;
  r.content_type = std::move(type);
  r.body = std::move(body);
  r.set_header("Content-Disposition", "attachment; filename=\"" + filename + "\"");
  r.set_header("Cache-Control", "no-store");
  return r;
}

HttpResponse export_study(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  std::ostringstream out;
  TRY_STATUS(storage::export_study_archive(ctx.db(), study.id, out));
  return download(out.str(), "application/gzip", "study_" + std::to_string(id) + ".tar.gz");
}

HttpResponse export_events(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  std::ostringstream out;
  TRY_STATUS(storage::export_events_csv(ctx.db(), study.id, out));
  return download(out.str(), "text/csv; charset=utf-8",
                  "study_" + std::to_string(id) + "_events.csv");
}

HttpResponse export_metrics(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  std::ostringstream out;
  TRY_STATUS(storage::export_participant_metrics_csv(ctx.db(), study.id, out));
  return download(out.str(), "text/csv; charset=utf-8",
                  "study_" + std::to_string(id) + "_metrics.csv");
}

HttpResponse list_demonstrations(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(after, query_int(ctx.req, "after_id", 0, 0, std::numeric_limits<std::int64_t>::max()));
  TRY_ASSIGN(limit, query_int(ctx.req, "limit", 100, 1, 1000));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  storage::DemonstrationFilter f;
  f.study_id = study.id;
  f.after_id = after;
  f.limit = limit;
  TRY_ASSIGN(list, ctx.db().demonstrations().list(f));
  json arr = json::array();
  for (const auto& d : list)
    arr.push_back({{"id", d.id},
                   {"session_id", d.session_id},
                   {"user_id", d.user_id},
                   {"condition_id", d.condition_id},
                   {"environment_id", d.environment_id},
                   {"time_ms", d.time_ms},
                   {"label", opt_json(d.label)},
                   {"arm", std::string(storage::to_string(d.arm))},
                   {"point_count", d.point_count},
                   {"image_bytes", d.image_bytes}});
  return json_reply(200, {{"demonstrations", arr}});
}

HttpResponse get_demonstration(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(d, ctx.db().demonstrations().get(id));
  auto truth = ctx.db().demonstrations().ground_truth(id);
  HttpResponse r;
  r.body = storage::demonstration_metadata_json(d, truth.ok() ? &truth.value() : nullptr);
  r.set_header("Cache-Control", "no-store");
  return r;
}

HttpResponse demonstration_pcd(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  std::error_code ec;
  const fs::path dir = fs::temp_directory_path(ec) / ("grasplab_export_" + random_token(12));
  if (ec) return error_reply(500, "internal", "no temporary directory");
  auto st = storage::export_demonstration(ctx.db(), id, dir);
  HttpResponse r;
  if (!st) {
    r = error_reply(st.error());
  } else {
    std::ifstream in(dir / ("demonstration_" + std::to_string(id) + ".pcd"), std::ios::binary);
    std::ostringstream body;
    body << in.rdbuf();
    r = download(body.str(), "application/octet-stream",
                 "demonstration_" + std::to_string(id) + ".pcd");
  }
  fs::remove_all(dir, ec);
  return r;
}

}  // namespace

// ---- queue hand-off ------------------------------------------------------------------

void App::Impl::release_environment(storage::Store& db, std::int64_t environment_id) {
  environments.release(environment_id);
  dispatch_queue(db);
}

void App::Impl::queue_touch(std::int64_t user_id, std::int64_t entry_id) {
  std::lock_guard lock(queue_mu);
  if (queue_seen.size() >= 100'000 && !queue_seen.count(user_id)) return;  // bounded
  queue_seen[user_id] = QueueSeen{entry_id, clock->now_ms()};
}

void App::Impl::queue_forget(std::int64_t user_id) {
  std::lock_guard lock(queue_mu);
  queue_seen.erase(user_id);
}

void App::Impl::dispatch_queue(storage::Store& db) {
  std::lock_guard lock(queue_mu);
  const std::int64_t now = clock->now_ms();
  const std::int64_t live_ms = config.queue_liveness_s * 1000;
  environments.expire_reservations(now, kReservationTimeoutMs);
  // a queue hand-out not entered whose participant stopped polling returns
  // at once (they are gone: closed the page, or a process that died)
  for (const EnvironmentSlot& slot : environments.snapshot()) {
    if (!slot.reserved_for_user || slot.holder_session_id) continue;
    auto it = queue_seen.find(*slot.reserved_for_user);
    if (it == queue_seen.end() || now - it->second.at_ms <= live_ms) continue;
    environments.release(slot.environment_id);
    (void)db.schedule().leave_queue(it->second.entry_id, now);
    log("queue: entry " + std::to_string(it->second.entry_id) +
        " did not enter its environment and stopped polling; environment " +
        std::to_string(slot.environment_id) + " returned");
    queue_seen.erase(it);
  }
  auto studies = db.studies().list_studies();
  if (!studies) return;
  // When this process last saw the entry's participant poll: an entry from
  // before a restart counts as seen at the start (-1: not yet seen here).
  const auto seen_at = [&](const storage::QueueEntry& e) -> std::int64_t {
    auto it = queue_seen.find(e.user_id);
    return it != queue_seen.end() && it->second.entry_id == e.id ? it->second.at_ms : -1;
  };
  // waiting entries whose participant stopped polling leave the queue
  for (const auto& s : *studies) {
    if (s.status != storage::StudyStatus::active) continue;
    auto w = db.schedule().waiting_entries(s.id);
    if (!w) continue;
    for (const storage::QueueEntry& e : *w) {
      const std::int64_t seen = seen_at(e);
      const std::int64_t last = seen >= 0 ? seen : std::max(started_at_ms, e.joined_at_ms);
      if (now - last <= live_ms) continue;
      (void)db.schedule().leave_queue(e.id, now);
      log("queue: entry " + std::to_string(e.id) + " expired (no poll for " +
          std::to_string((now - last) / 1000) + " s)");
      queue_seen.erase(e.user_id);
    }
  }
  for (;;) {
    const auto env = environments.first_free();
    if (!env) return;
    // the study whose oldest waiting participant waited longest goes first
    std::optional<std::pair<std::int64_t, std::int64_t>> best;  // (joined_at, study)
    for (const auto& s : *studies) {
      if (s.status != storage::StudyStatus::active) continue;
      auto w = db.schedule().waiting_entries(s.id);
      if (!w || w->empty()) continue;
      if (!best || w->front().joined_at_ms < best->first) best = {w->front().joined_at_ms, s.id};
    }
    if (!best) return;
    auto e = db.schedule().assign_next(best->second, *env, now);
    if (!e) return;
    environments.reserve(*env, e->user_id, now);
  }
}

void register_study_routes(App::Impl& app) {
  auto& r = app.router;
  using A = Access;
  r.add("GET", "/api/studies", A::researcher, "list studies", list_studies);
  r.add("POST", "/api/studies", A::researcher, "create a study (with the three paper conditions)",
        create_study);
  r.add("GET", "/api/studies/{id}", A::researcher, "a study with its conditions", get_study);
  r.add("PATCH", "/api/studies/{id}", A::researcher, "edit a study", patch_study);
  r.add("GET", "/api/studies/{id}/conditions", A::researcher, "conditions of a study",
        list_conditions);
  r.add("POST", "/api/studies/{id}/conditions", A::researcher, "add a condition", create_condition);
  r.add("PATCH", "/api/conditions/{id}", A::researcher, "edit a condition", patch_condition);
  r.add("GET", "/api/studies/{id}/assignments", A::researcher,
        "participants per condition (balanced assignment)", assignment_counts);
  r.add("GET", "/api/studies/{id}/sessions", A::researcher, "participant sessions of a study",
        list_sessions);
  r.add("POST", "/api/sessions/{id}/end", A::researcher, "end a live session (aborted)",
        end_session_by_researcher);
  r.add("GET", "/api/studies/{id}/leaderboard", A::authenticated, "best scores of the study",
        leaderboard);
  r.add("GET", "/api/environments", A::researcher, "environments and whether they are busy",
        list_environments);
  r.add("POST", "/api/environments", A::researcher, "add an environment (simulated scene)",
        create_environment);
  r.add("GET", "/api/environments/{id}", A::researcher, "one environment", get_environment);
  r.add("POST", "/api/studies/{id}/slots", A::researcher, "create one or recurring slots",
        create_slots);
  r.add("GET", "/api/studies/{id}/slots", A::researcher, "slots with their bookings", list_slots);
  r.add("DELETE", "/api/slots/{id}", A::researcher, "delete a slot without bookings", delete_slot);
  r.add("GET", "/api/studies/{id}/open-slots", A::participant, "slots a participant can book",
        open_slots);
  r.add("POST", "/api/slots/{id}/book", A::participant, "book a slot (atomic)", book_slot);
  r.add("GET", "/api/me/appointments", A::participant, "my bookings", my_appointments);
  r.add("DELETE", "/api/appointments/{id}", A::participant, "cancel my booking",
        cancel_appointment);
  r.add("GET", "/api/me/session", A::participant,
        "may I enter? state none|wait|enter|active|ended (?study_id=)", my_session);
  r.add("POST", "/api/studies/{id}/enter", A::participant,
        "start my session (inside my slot or after a queue hand-off)", enter_study);
  r.add("POST", "/api/me/finish", A::participant, "end my session; returns the completion code",
        finish_my_session);
  r.add("POST", "/api/studies/{id}/queue", A::participant, "join the walk-in queue", join_queue);
  r.add("GET", "/api/queue/{id}", A::participant, "my queue position and estimated wait",
        get_queue_entry);
  r.add("DELETE", "/api/queue/{id}", A::participant, "leave the queue", leave_queue);
  r.add("GET", "/api/studies/{id}/queue", A::researcher, "who waits in the queue", study_queue);
  r.add("POST", "/api/studies/{id}/links", A::researcher, "generate one-time participant links",
        create_links);
  r.add("GET", "/api/studies/{id}/links", A::researcher, "participant links and their use",
        list_links);
  r.add("GET", "/p/{token}", A::public_, "open a one-time participant link (redirects)", open_link);
  r.add("GET", "/s/{token}", A::public_,
        "open a study's open link with the platform's ids (redirects)", open_study_link);
  r.add("POST", "/api/studies/{id}/open-link", A::researcher,
        "create or replace the study's open link", create_open_link);
  r.add("DELETE", "/api/studies/{id}/open-link", A::researcher, "close the study's open link",
        delete_open_link);
  r.add("GET", "/api/studies/{id}/participants", A::researcher,
        "participant records: crowd platform ids and consent", list_study_participants);
  r.add("POST", "/api/me/consent", A::participant, "accept or decline the study's consent",
        record_consent);
  r.add("GET", "/api/probe", A::authenticated,
        "bytes for the browser check's throughput probe (?bytes=, at most 1 MiB)",
        throughput_probe);
  r.add("POST", "/api/participant/enter", A::public_, "claim a one-time participant link (JSON)",
        enter_with_token);
  r.add("GET", "/api/studies/{id}/export", A::researcher, "the whole study as .tar.gz",
        export_study);
  r.add("GET", "/api/studies/{id}/events.csv", A::researcher, "event log as CSV", export_events);
  r.add("GET", "/api/studies/{id}/metrics.csv", A::researcher, "per-participant measures as CSV",
        export_metrics);
  r.add("GET", "/api/studies/{id}/demonstrations", A::researcher, "demonstrations of a study",
        list_demonstrations);
  r.add("GET", "/api/demonstrations/{id}", A::researcher, "a demonstration's metadata (JSON)",
        get_demonstration);
  r.add("GET", "/api/demonstrations/{id}/pcd", A::researcher, "a demonstration's cloud as PCD",
        demonstration_pcd);
}

}  // namespace grasplab::server
