// PostgreSQL repositories: studies, conditions, environments.
#include <string>

#include "pg_repos.hpp"
#include "validate.hpp"

namespace grasplab::storage::detail::pg {
namespace {

constexpr const char* kStudySelect =
    "SELECT id, name, description, start_ms, end_ms, session_length_s, repeatable, "
    "anonymous_allowed, status, created_by, created_at_ms, platform, completion_redirect, "
    "repeat_rule, consent_text, open_token, stream_limits_json FROM studies";

Result<Study> read_study(Stmt& s) {
  Study t;
  t.id = s.i64(0);
  t.name = s.text(1);
  t.description = s.text(2);
  t.start_ms = s.opt_i64(3);
  t.end_ms = s.opt_i64(4);
  t.session_length_s = s.i64(5);
  t.repeatable = s.i64(6) != 0;
  t.anonymous_allowed = s.i64(7) != 0;
  Result<StudyStatus> st = parse_study_status(s.text(8));
  if (!st.ok()) return make_error("corrupt", "stored study status is invalid");
  t.status = *st;
  t.created_by = s.opt_i64(9);
  t.created_at_ms = s.i64(10);
  Result<CrowdPlatform> pl = parse_crowd_platform(s.text(11));
  if (!pl.ok()) return make_error("corrupt", "stored study platform is invalid");
  t.platform = *pl;
  t.completion_redirect = s.text(12);
  Result<RepeatRule> rr = parse_repeat_rule(s.text(13));
  if (!rr.ok()) return make_error("corrupt", "stored study repeat rule is invalid");
  t.repeat_rule = *rr;
  t.consent_text = s.text(14);
  t.open_token = s.opt_text(15);
  t.stream_limits_json = s.text(16);
  return t;
}

// The crowd settings of a study (both create and update).
Status check_crowd_fields(const std::string& redirect, const std::string& consent,
                          const std::optional<std::string>& open_token,
                          const std::string& stream_limits_json) {
  GL_TRY(check_json("stream_limits_json", stream_limits_json, kMaxStreamLimitsJson));
  GL_TRY(check_redirect_url("completion_redirect", redirect));
  GL_TRY(check_text("consent_text", consent, 0, kMaxDescription));
  if (open_token) {
    GL_TRY(check_text("open_token", *open_token, kMinOpenToken, kMaxOpenToken));
    for (char c : *open_token)
      if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
            c == '_' || c == '-'))
        return make_error("invalid_argument", "open_token may hold only A-Z a-z 0-9 _ -",
                          "open_token");
  }
  return ok_status();
}

constexpr const char* kParticipantSelect =
    "SELECT study_id, user_id, platform, platform_pid, platform_study_id, platform_session_id, "
    "attempt, consent, consent_at_ms, created_at_ms FROM study_participants";

Result<StudyParticipant> read_participant(Stmt& s) {
  StudyParticipant p;
  p.study_id = s.i64(0);
  p.user_id = s.i64(1);
  Result<CrowdPlatform> pl = parse_crowd_platform(s.text(2));
  if (!pl.ok()) return make_error("corrupt", "stored participant platform is invalid");
  p.platform = *pl;
  p.platform_pid = s.opt_text(3);
  p.platform_study_id = s.opt_text(4);
  p.platform_session_id = s.opt_text(5);
  p.attempt = s.i64(6);
  Result<ConsentState> c = parse_consent_state(s.text(7));
  if (!c.ok()) return make_error("corrupt", "stored consent state is invalid");
  p.consent = *c;
  p.consent_at_ms = s.opt_i64(8);
  p.created_at_ms = s.i64(9);
  return p;
}

Status check_participant(const StudyParticipant& p) {
  GL_TRY(check_id("study_id", p.study_id));
  GL_TRY(check_id("user_id", p.user_id));
  if (p.platform_pid) GL_TRY(check_platform_id("platform_pid", *p.platform_pid));
  if (p.platform_study_id) GL_TRY(check_platform_id("platform_study_id", *p.platform_study_id));
  if (p.platform_session_id)
    GL_TRY(check_platform_id("platform_session_id", *p.platform_session_id));
  GL_TRY(check_range("attempt", p.attempt, 0, 1'000'000));
  return ok_status();
}

Status check_study_fields(const std::string& name, const std::string& description,
                          const std::optional<std::int64_t>& start,
                          const std::optional<std::int64_t>& end, std::int64_t length_s) {
  GL_TRY(check_text("name", name, 1, kMaxName));
  GL_TRY(check_text("description", description, 0, kMaxDescription));
  GL_TRY(check_range("session_length_s", length_s, kMinSessionLengthS, kMaxSessionLengthS));
  if (start && end && *end < *start)
    return make_error("invalid_argument", "end_ms must not be before start_ms", "end_ms");
  return ok_status();
}

Result<Condition> read_condition(Stmt& s) {
  Condition c;
  c.id = s.i64(0);
  c.study_id = s.i64(1);
  c.name = s.text(2);
  Result<FeedbackLevel> f = parse_feedback_level(s.text(3));
  if (!f.ok()) return make_error("corrupt", "stored feedback level is invalid");
  c.feedback = *f;
  c.interface_layout = s.text(4);
  return c;
}

class PgStudies final : public StudyRepository {
 public:
  explicit PgStudies(Db& db) : db_(db) {}

  Result<Study> create_study(const NewStudy& n) override {
    GL_TRY(check_study_fields(n.name, n.description, n.start_ms, n.end_ms, n.session_length_s));
    GL_TRY(check_opt_id("created_by", n.created_by));
    GL_TRY(check_crowd_fields(n.completion_redirect, n.consent_text, n.open_token,
                              n.stream_limits_json));
    GL_LOCK(db_);
    return db_.write("create study", [&]() -> Result<Study> {
      PG_PREPARE(s, db_,
                 "INSERT INTO studies(name, description, start_ms, end_ms, session_length_s, "
                 "repeatable, anonymous_allowed, status, created_by, created_at_ms, platform, "
                 "completion_redirect, repeat_rule, consent_text, open_token, stream_limits_json) "
                 "VALUES(?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
      s.bind(1, n.name).bind(2, n.description).bind(3, n.start_ms).bind(4, n.end_ms);
      s.bind(5, n.session_length_s).bind(6, n.repeatable).bind(7, n.anonymous_allowed);
      s.bind(8, to_string(n.status)).bind(9, n.created_by).bind(10, n.created_at_ms);
      s.bind(11, to_string(n.platform)).bind(12, n.completion_redirect);
      s.bind(13, to_string(n.repeat_rule)).bind(14, n.consent_text).bind(15, n.open_token);
      s.bind(16, n.stream_limits_json);
      if (Status st = s.run("create study"); !st.ok()) {
        Error e = st.error();
        if (e.code == "conflict") {
          e.message = "another study has this open link token";
          e.field = "open_token";
        }
        return e;
      }
      return get_locked(db_.last_insert_id());
    });
  }

  Status update_study(const Study& t) override {
    GL_TRY(check_id("id", t.id));
    GL_TRY(check_study_fields(t.name, t.description, t.start_ms, t.end_ms, t.session_length_s));
    GL_TRY(check_crowd_fields(t.completion_redirect, t.consent_text, t.open_token,
                              t.stream_limits_json));
    GL_LOCK(db_);
    return db_.write("update study", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE studies SET name=?, description=?, start_ms=?, end_ms=?, "
                 "session_length_s=?, repeatable=?, anonymous_allowed=?, status=?, platform=?, "
                 "completion_redirect=?, repeat_rule=?, consent_text=?, open_token=?, "
                 "stream_limits_json=? WHERE id=?");
      s.bind(1, t.name).bind(2, t.description).bind(3, t.start_ms).bind(4, t.end_ms);
      s.bind(5, t.session_length_s).bind(6, t.repeatable).bind(7, t.anonymous_allowed);
      s.bind(8, to_string(t.status)).bind(9, to_string(t.platform));
      s.bind(10, t.completion_redirect).bind(11, to_string(t.repeat_rule));
      s.bind(12, t.consent_text).bind(13, t.open_token).bind(14, t.stream_limits_json);
      s.bind(15, t.id);
      if (Status st = s.run("update study"); !st.ok()) {
        Error e = st.error();
        if (e.code == "conflict") {
          e.message = "another study has this open link token";
          e.field = "open_token";
        }
        return e;
      }
      if (db_.changes() == 0) return not_found("study " + std::to_string(t.id) + " does not exist");
      return ok_status();
    });
  }

  Result<Study> get_study(std::int64_t id) override {
    GL_LOCK(db_);
    return get_locked(id);
  }

  Result<std::vector<Study>> list_studies() override {
    GL_LOCK(db_);
    static const std::string sql = std::string(kStudySelect) + " ORDER BY id";
    PG_PREPARE(s, db_, sql.c_str());
    std::vector<Study> out;
    for (;;) {
      Result<bool> row = s.step("list studies");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<Study> t = read_study(s);
      if (!t.ok()) return t.error();
      out.push_back(std::move(*t));
    }
    return out;
  }

  Result<Study> find_study_by_open_token(const std::string& token) override {
    if (token.empty() || token.size() > kMaxOpenToken)
      return not_found("no study has this open link");
    GL_LOCK(db_);
    static const std::string sql = std::string(kStudySelect) + " WHERE open_token = ?";
    PG_PREPARE(s, db_, sql.c_str());
    s.bind(1, token);
    Result<bool> row = s.step("find study by open link");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("no study has this open link");
    return read_study(s);
  }

  Result<Condition> create_condition(const NewCondition& c) override {
    GL_TRY(check_id("study_id", c.study_id));
    GL_TRY(check_text("name", c.name, 1, kMaxName));
    GL_TRY(check_text("interface_layout", c.interface_layout, 1, kMaxLayout));
    GL_LOCK(db_);
    return db_.write("create condition", [&]() -> Result<Condition> {
      PG_PREPARE(s, db_,
                 "INSERT INTO conditions(study_id, name, feedback_level, interface_layout) "
                 "VALUES(?,?,?,?)");
      s.bind(1, c.study_id).bind(2, c.name).bind(3, to_string(c.feedback));
      s.bind(4, c.interface_layout);
      if (Status st = s.run("create condition"); !st.ok()) {
        Error e = st.error();
        if (e.code == "conflict") {
          e.message = "the study already has a condition with this name";
          e.field = "name";
        } else if (e.code == "not_found") {
          e.message = "study " + std::to_string(c.study_id) + " does not exist";
          e.field = "study_id";
        }
        return e;
      }
      return condition_locked(db_.last_insert_id());
    });
  }

  Status update_condition(const Condition& c) override {
    GL_TRY(check_id("id", c.id));
    GL_TRY(check_text("name", c.name, 1, kMaxName));
    GL_TRY(check_text("interface_layout", c.interface_layout, 1, kMaxLayout));
    GL_LOCK(db_);
    return db_.write("update condition", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE conditions SET name=?, feedback_level=?, interface_layout=? WHERE id=?");
      s.bind(1, c.name).bind(2, to_string(c.feedback)).bind(3, c.interface_layout).bind(4, c.id);
      GL_TRY(s.run("update condition"));
      if (db_.changes() == 0)
        return not_found("condition " + std::to_string(c.id) + " does not exist");
      return ok_status();
    });
  }

  Result<Condition> get_condition(std::int64_t id) override {
    GL_LOCK(db_);
    return condition_locked(id);
  }

  Result<std::vector<Condition>> list_conditions(std::int64_t study_id) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT id, study_id, name, feedback_level, interface_layout FROM conditions "
               "WHERE study_id = ? ORDER BY id");
    s.bind(1, study_id);
    std::vector<Condition> out;
    for (;;) {
      Result<bool> row = s.step("list conditions");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<Condition> c = read_condition(s);
      if (!c.ok()) return c.error();
      out.push_back(std::move(*c));
    }
    return out;
  }

  Result<ConditionAssignment> assign_condition_balanced(std::int64_t study_id, std::int64_t user_id,
                                                        std::int64_t now_ms) override {
    GL_TRY(check_id("study_id", study_id));
    GL_TRY(check_id("user_id", user_id));
    GL_LOCK(db_);
    // The study's row lock (FOR NO KEY UPDATE, to COMMIT) is taken before
    // reading the counts, so two processes cannot both see the same minimum.
    return db_.write("assign condition", [&]() -> Result<ConditionAssignment> {
      {
        PG_PREPARE(l, db_, "SELECT id FROM studies WHERE id = ? FOR NO KEY UPDATE");
        l.bind(1, study_id);
        Result<bool> row = l.step("lock study");
        if (!row.ok()) return row.error();
        if (!*row) return not_found("study " + std::to_string(study_id) + " has no conditions");
      }
      Result<ConditionAssignment> existing = assignment_locked(study_id, user_id);
      if (existing.ok()) return existing;
      if (existing.error().code != "not_found") return existing.error();
      PG_PREPARE(pick, db_,
                 "SELECT c.id FROM conditions c LEFT JOIN condition_assignments a "
                 "ON a.condition_id = c.id WHERE c.study_id = ? "
                 "GROUP BY c.id ORDER BY count(a.user_id), c.id LIMIT 1");
      pick.bind(1, study_id);
      Result<bool> row = pick.step("pick condition");
      if (!row.ok()) return row.error();
      if (!*row) return not_found("study " + std::to_string(study_id) + " has no conditions");
      ConditionAssignment a;
      a.study_id = study_id;
      a.user_id = user_id;
      a.condition_id = pick.i64(0);
      a.assigned_at_ms = now_ms;
      a.newly_assigned = true;
      PG_PREPARE(ins, db_,
                 "INSERT INTO condition_assignments(study_id, user_id, condition_id, "
                 "assigned_at_ms) VALUES(?,?,?,?)");
      ins.bind(1, study_id).bind(2, user_id).bind(3, a.condition_id).bind(4, now_ms);
      if (Status st = ins.run("assign condition"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") {
          e.message = "user " + std::to_string(user_id) + " does not exist";
          e.field = "user_id";
        }
        return e;
      }
      return a;
    });
  }

  Result<ConditionAssignment> get_assignment(std::int64_t study_id, std::int64_t user_id) override {
    GL_LOCK(db_);
    return assignment_locked(study_id, user_id);
  }

  Result<std::vector<std::pair<std::int64_t, std::int64_t>>> assignment_counts(
      std::int64_t study_id) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT c.id, count(a.user_id) FROM conditions c LEFT JOIN condition_assignments a "
               "ON a.condition_id = c.id WHERE c.study_id = ? GROUP BY c.id ORDER BY c.id");
    s.bind(1, study_id);
    std::vector<std::pair<std::int64_t, std::int64_t>> out;
    for (;;) {
      Result<bool> row = s.step("count assignments");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.emplace_back(s.i64(0), s.i64(1));
    }
    return out;
  }

  Result<StudyParticipant> add_participant(const StudyParticipant& p) override {
    GL_TRY(check_participant(p));
    GL_LOCK(db_);
    return db_.write("add participant", [&]() -> Result<StudyParticipant> {
      std::int64_t attempt = p.attempt;
      if (attempt == 0) {
        // the next attempt of this platform id, inside the write transaction
        PG_PREPARE(n, db_,
                   "SELECT coalesce(max(attempt), 0) FROM study_participants "
                   "WHERE study_id = ? AND platform_pid = ?");
        n.bind(1, p.study_id).bind(2, p.platform_pid);
        Result<bool> row = n.step("next attempt");
        if (!row.ok()) return row.error();
        attempt = n.i64(0) + 1;
      }
      PG_PREPARE(s, db_,
                 "INSERT INTO study_participants(study_id, user_id, platform, platform_pid, "
                 "platform_study_id, platform_session_id, attempt, consent, consent_at_ms, "
                 "created_at_ms) VALUES(?,?,?,?,?,?,?,?,?,?)");
      s.bind(1, p.study_id).bind(2, p.user_id).bind(3, to_string(p.platform));
      s.bind(4, p.platform_pid).bind(5, p.platform_study_id).bind(6, p.platform_session_id);
      s.bind(7, attempt).bind(8, to_string(p.consent)).bind(9, p.consent_at_ms);
      s.bind(10, p.created_at_ms);
      if (Status st = s.run("add participant"); !st.ok()) {
        Error e = st.error();
        if (e.code == "conflict") {
          e.message = "this participant or platform id already has a record in the study";
          e.field = "platform_pid";
        } else if (e.code == "not_found") {
          e.message = "the study or user does not exist";
          e.field = "study_id";
        }
        return e;
      }
      return participant_locked(p.study_id, p.user_id);
    });
  }

  Result<StudyParticipant> get_participant(std::int64_t study_id, std::int64_t user_id) override {
    GL_LOCK(db_);
    return participant_locked(study_id, user_id);
  }

  Result<StudyParticipant> find_platform_participant(std::int64_t study_id,
                                                     const std::string& platform_pid) override {
    GL_LOCK(db_);
    static const std::string sql = std::string(kParticipantSelect) +
                                   " WHERE study_id = ? AND platform_pid = ? "
                                   "ORDER BY attempt DESC LIMIT 1";
    PG_PREPARE(s, db_, sql.c_str());
    s.bind(1, study_id).bind(2, platform_pid);
    Result<bool> row = s.step("find platform participant");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("no participant with this platform id in the study");
    return read_participant(s);
  }

  Status set_consent(std::int64_t study_id, std::int64_t user_id, ConsentState consent,
                     std::int64_t now_ms) override {
    GL_TRY(check_id("study_id", study_id));
    GL_TRY(check_id("user_id", user_id));
    GL_LOCK(db_);
    return db_.write("record consent", [&]() -> Status {
      PG_PREPARE(u, db_,
                 "UPDATE study_participants SET consent = ?, consent_at_ms = ? "
                 "WHERE study_id = ? AND user_id = ?");
      u.bind(1, to_string(consent)).bind(2, now_ms).bind(3, study_id).bind(4, user_id);
      GL_TRY(u.run("record consent"));
      if (db_.changes() > 0) return ok_status();
      PG_PREPARE(s, db_,
                 "INSERT INTO study_participants(study_id, user_id, platform, attempt, consent, "
                 "consent_at_ms, created_at_ms) VALUES(?,?,'none',1,?,?,?)");
      s.bind(1, study_id).bind(2, user_id).bind(3, to_string(consent)).bind(4, now_ms);
      s.bind(5, now_ms);
      if (Status st = s.run("record consent"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") {
          e.message = "the study or user does not exist";
          e.field = "study_id";
        }
        return e;
      }
      return ok_status();
    });
  }

  Result<std::vector<StudyParticipant>> list_participants(std::int64_t study_id) override {
    GL_LOCK(db_);
    static const std::string sql =
        std::string(kParticipantSelect) + " WHERE study_id = ? ORDER BY user_id";
    PG_PREPARE(s, db_, sql.c_str());
    s.bind(1, study_id);
    std::vector<StudyParticipant> out;
    for (;;) {
      Result<bool> row = s.step("list participants");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<StudyParticipant> p = read_participant(s);
      if (!p.ok()) return p.error();
      out.push_back(std::move(*p));
    }
    return out;
  }

 private:
  Result<StudyParticipant> participant_locked(std::int64_t study_id, std::int64_t user_id) {
    static const std::string sql =
        std::string(kParticipantSelect) + " WHERE study_id = ? AND user_id = ?";
    PG_PREPARE(s, db_, sql.c_str());
    s.bind(1, study_id).bind(2, user_id);
    Result<bool> row = s.step("read participant");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("user has no participant record in this study");
    return read_participant(s);
  }

  Result<Study> get_locked(std::int64_t id) {
    static const std::string sql = std::string(kStudySelect) + " WHERE id = ?";
    PG_PREPARE(s, db_, sql.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read study");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("study " + std::to_string(id) + " does not exist");
    return read_study(s);
  }

  Result<Condition> condition_locked(std::int64_t id) {
    PG_PREPARE(s, db_,
               "SELECT id, study_id, name, feedback_level, interface_layout FROM conditions "
               "WHERE id = ?");
    s.bind(1, id);
    Result<bool> row = s.step("read condition");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("condition " + std::to_string(id) + " does not exist");
    return read_condition(s);
  }

  Result<ConditionAssignment> assignment_locked(std::int64_t study_id, std::int64_t user_id) {
    PG_PREPARE(s, db_,
               "SELECT condition_id, assigned_at_ms FROM condition_assignments "
               "WHERE study_id = ? AND user_id = ?");
    s.bind(1, study_id).bind(2, user_id);
    Result<bool> row = s.step("read assignment");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("user has no condition in this study");
    ConditionAssignment a;
    a.study_id = study_id;
    a.user_id = user_id;
    a.condition_id = s.i64(0);
    a.assigned_at_ms = s.i64(1);
    return a;
  }

  Db& db_;
};

Environment read_environment(Stmt& s) {
  Environment e;
  e.id = s.i64(0);
  e.name = s.text(1);
  e.object_set = s.text(2);
  e.seed = s.i64(3);
  e.scene_state_json = s.opt_text(4);
  e.scene_version = s.i64(5);
  e.created_at_ms = s.i64(6);
  e.updated_at_ms = s.i64(7);
  return e;
}

class PgEnvironments final : public EnvironmentRepository {
 public:
  explicit PgEnvironments(Db& db) : db_(db) {}

  Result<Environment> create(const NewEnvironment& n) override {
    GL_TRY(check_text("name", n.name, 1, kMaxName));
    GL_TRY(check_text("object_set", n.object_set, 1, kMaxName));
    GL_LOCK(db_);
    return db_.write("create environment", [&]() -> Result<Environment> {
      PG_PREPARE(s, db_,
                 "INSERT INTO environments(name, object_set, seed, scene_state_json, "
                 "scene_version, created_at_ms, updated_at_ms) VALUES(?,?,?,NULL,0,?,?)");
      s.bind(1, n.name).bind(2, n.object_set).bind(3, n.seed).bind(4, n.created_at_ms);
      s.bind(5, n.created_at_ms);
      if (Status st = s.run("create environment"); !st.ok()) {
        Error e = st.error();
        if (e.code == "conflict") {
          e.message = "an environment with this name exists";
          e.field = "name";
        }
        return e;
      }
      return get_locked(db_.last_insert_id());
    });
  }

  Result<Environment> get(std::int64_t id) override {
    GL_LOCK(db_);
    return get_locked(id);
  }

  Result<std::vector<Environment>> list() override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT id, name, object_set, seed, scene_state_json, scene_version, "
               "created_at_ms, updated_at_ms FROM environments ORDER BY id");
    std::vector<Environment> out;
    for (;;) {
      Result<bool> row = s.step("list environments");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.push_back(read_environment(s));
    }
    return out;
  }

  Result<std::int64_t> save_scene_state(std::int64_t id, const std::string& scene_json,
                                        std::int64_t expected_version,
                                        std::int64_t now_ms) override {
    GL_TRY(check_json("scene_state_json", scene_json, kMaxSceneState));
    GL_LOCK(db_);
    return db_.write("save scene state", [&]() -> Result<std::int64_t> {
      PG_PREPARE(s, db_,
                 "UPDATE environments SET scene_state_json = ?, scene_version = scene_version + 1, "
                 "updated_at_ms = ? WHERE id = ? AND scene_version = ?");
      s.bind(1, scene_json).bind(2, now_ms).bind(3, id).bind(4, expected_version);
      GL_TRY(s.run("save scene state"));
      if (db_.changes() == 1) return expected_version + 1;
      Result<Environment> e = get_locked(id);
      if (!e.ok()) return e.error();
      return make_error("conflict",
                        "scene version is " + std::to_string(e->scene_version) + ", not " +
                            std::to_string(expected_version),
                        "expected_version");
    });
  }

 private:
  Result<Environment> get_locked(std::int64_t id) {
    PG_PREPARE(s, db_,
               "SELECT id, name, object_set, seed, scene_state_json, scene_version, "
               "created_at_ms, updated_at_ms FROM environments WHERE id = ?");
    s.bind(1, id);
    Result<bool> row = s.step("read environment");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("environment " + std::to_string(id) + " does not exist");
    return read_environment(s);
  }

  Db& db_;
};

}  // namespace

std::unique_ptr<StudyRepository> make_study_repository(Db& db) {
  return std::make_unique<PgStudies>(db);
}
std::unique_ptr<EnvironmentRepository> make_environment_repository(Db& db) {
  return std::make_unique<PgEnvironments>(db);
}

}  // namespace grasplab::storage::detail::pg
