// PostgreSQL repositories: participant sessions and the append-only event log.
#include <string>

#include "pg_repos.hpp"
#include "validate.hpp"

namespace grasplab::storage::detail::pg {
namespace {

constexpr const char* kSessionSelect =
    "SELECT id, user_id, study_id, condition_id, environment_id, slot_id, link_id, "
    "started_at_ms, ended_at_ms, status, score, completion_code, successful_pickups, "
    "failed_pickups, successful_placements, failed_placements FROM participant_sessions";

Result<ParticipantSession> read_session(Stmt& s) {
  ParticipantSession p;
  p.id = s.i64(0);
  p.user_id = s.i64(1);
  p.study_id = s.i64(2);
  p.condition_id = s.i64(3);
  p.environment_id = s.i64(4);
  p.slot_id = s.opt_i64(5);
  p.link_id = s.opt_i64(6);
  p.started_at_ms = s.i64(7);
  p.ended_at_ms = s.opt_i64(8);
  Result<SessionStatus> st = parse_session_status(s.text(9));
  if (!st.ok()) return make_error("corrupt", "stored session status is invalid");
  p.status = *st;
  p.score = s.i64(10);
  p.completion_code = s.opt_text(11);
  p.measures.successful_pickups = s.i64(12);
  p.measures.failed_pickups = s.i64(13);
  p.measures.successful_placements = s.i64(14);
  p.measures.failed_placements = s.i64(15);
  return p;
}

Result<std::vector<ParticipantSession>> read_sessions(Stmt& s) {
  std::vector<ParticipantSession> out;
  for (;;) {
    Result<bool> row = s.step("list sessions");
    if (!row.ok()) return row.error();
    if (!*row) break;
    Result<ParticipantSession> p = read_session(s);
    if (!p.ok()) return p.error();
    out.push_back(std::move(*p));
  }
  return out;
}

Status check_measures(const SessionMeasures& m) {
  constexpr std::int64_t kMax = 1'000'000;
  GL_TRY(check_range("measures.successful_pickups", m.successful_pickups, 0, kMax));
  GL_TRY(check_range("measures.failed_pickups", m.failed_pickups, 0, kMax));
  GL_TRY(check_range("measures.successful_placements", m.successful_placements, 0, kMax));
  GL_TRY(check_range("measures.failed_placements", m.failed_placements, 0, kMax));
  return ok_status();
}

class PgSessions final : public SessionRepository {
 public:
  explicit PgSessions(Db& db) : db_(db) {}

  Result<ParticipantSession> start(const NewParticipantSession& n) override {
    GL_TRY(check_id("user_id", n.user_id));
    GL_TRY(check_id("study_id", n.study_id));
    GL_TRY(check_id("condition_id", n.condition_id));
    GL_TRY(check_id("environment_id", n.environment_id));
    GL_TRY(check_opt_id("slot_id", n.slot_id));
    GL_TRY(check_opt_id("link_id", n.link_id));
    GL_LOCK(db_);
    return db_.write("start session", [&]() -> Result<ParticipantSession> {
      PG_PREPARE(c, db_, "SELECT study_id FROM conditions WHERE id = ?");
      c.bind(1, n.condition_id);
      Result<bool> row = c.step("read condition");
      if (!row.ok()) return row.error();
      if (!*row)
        return make_error("not_found",
                          "condition " + std::to_string(n.condition_id) + " does not exist",
                          "condition_id");
      if (c.i64(0) != n.study_id)
        return make_error("invalid_argument", "the condition belongs to another study",
                          "condition_id");
      PG_PREPARE(s, db_,
                 "INSERT INTO participant_sessions(user_id, study_id, condition_id, "
                 "environment_id, slot_id, link_id, started_at_ms, status) "
                 "VALUES(?,?,?,?,?,?,?,'active')");
      s.bind(1, n.user_id).bind(2, n.study_id).bind(3, n.condition_id).bind(4, n.environment_id);
      s.bind(5, n.slot_id).bind(6, n.link_id).bind(7, n.started_at_ms);
      if (Status st = s.run("start session"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") e.message = "the user, environment, slot or link does not exist";
        return e;
      }
      return get_locked(db_.last_insert_id());
    });
  }

  Result<ParticipantSession> get(std::int64_t id) override {
    GL_LOCK(db_);
    return get_locked(id);
  }

  Status update_progress(std::int64_t id, std::int64_t score, const SessionMeasures& m) override {
    GL_TRY(check_measures(m));
    GL_TRY(check_range("score", score, -1'000'000'000, 1'000'000'000));
    GL_LOCK(db_);
    return db_.write("update session progress", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE participant_sessions SET score = ?, successful_pickups = ?, "
                 "failed_pickups = ?, successful_placements = ?, failed_placements = ? "
                 "WHERE id = ? AND status = 'active'");
      s.bind(1, score).bind(2, m.successful_pickups).bind(3, m.failed_pickups);
      s.bind(4, m.successful_placements).bind(5, m.failed_placements).bind(6, id);
      GL_TRY(s.run("update session progress"));
      if (db_.changes() == 1) return ok_status();
      Result<ParticipantSession> p = get_locked(id);
      if (!p.ok()) return p.error();
      return make_error("conflict", "session " + std::to_string(id) + " has ended", "session_id");
    });
  }

  Status end(std::int64_t id, std::int64_t ended_at_ms, SessionStatus status,
             std::optional<std::string> completion_code) override {
    if (status == SessionStatus::active)
      return make_error("invalid_argument", "a session ends as completed or aborted", "status");
    GL_TRY(check_opt_text("completion_code", completion_code, 1, kMaxCompletionCode));
    GL_LOCK(db_);
    return db_.write("end session", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE participant_sessions SET ended_at_ms = ?, status = ?, "
                 "completion_code = ? WHERE id = ? AND status = 'active'");
      s.bind(1, ended_at_ms).bind(2, to_string(status)).bind(3, completion_code).bind(4, id);
      GL_TRY(s.run("end session"));
      if (db_.changes() == 1) return ok_status();
      Result<ParticipantSession> p = get_locked(id);
      if (!p.ok()) return p.error();
      return make_error("conflict", "session " + std::to_string(id) + " has already ended",
                        "session_id");
    });
  }

  Result<std::vector<ParticipantSession>> list_by_study(std::int64_t study_id,
                                                        std::int64_t after_id,
                                                        std::int64_t limit) override {
    GL_TRY(check_limit(limit));
    GL_LOCK(db_);
    static const std::string q =
        std::string(kSessionSelect) + " WHERE study_id = ? AND id > ? ORDER BY id LIMIT ?";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, study_id).bind(2, after_id).bind(3, limit);
    return read_sessions(s);
  }

  Result<std::vector<ParticipantSession>> list_by_user(std::int64_t user_id) override {
    GL_LOCK(db_);
    static const std::string q = std::string(kSessionSelect) + " WHERE user_id = ? ORDER BY id";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, user_id);
    return read_sessions(s);
  }

  Result<std::int64_t> count_by_user_in_study(std::int64_t user_id,
                                              std::int64_t study_id) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT count(*) FROM participant_sessions WHERE user_id = ? AND study_id = ?");
    s.bind(1, user_id).bind(2, study_id);
    Result<bool> row = s.step("count sessions");
    if (!row.ok()) return row.error();
    return s.i64(0);
  }

  Result<std::vector<std::pair<std::int64_t, std::int64_t>>> leaderboard(
      std::int64_t study_id, std::int64_t limit) override {
    GL_TRY(check_limit(limit));
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT user_id, max(score) AS best, min(started_at_ms) AS first "
               "FROM participant_sessions WHERE study_id = ? GROUP BY user_id "
               "ORDER BY best DESC, first, user_id LIMIT ?");
    s.bind(1, study_id).bind(2, limit);
    std::vector<std::pair<std::int64_t, std::int64_t>> out;
    for (;;) {
      Result<bool> row = s.step("leaderboard");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.emplace_back(s.i64(0), s.i64(1));
    }
    return out;
  }

 private:
  Result<ParticipantSession> get_locked(std::int64_t id) {
    static const std::string q = std::string(kSessionSelect) + " WHERE id = ?";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read session");
    if (!row.ok()) return row.error();
    if (!*row)
      return make_error("not_found", "session " + std::to_string(id) + " does not exist",
                        "session_id");
    return read_session(s);
  }

  Db& db_;
};

Result<std::vector<Event>> read_events(Stmt& s) {
  std::vector<Event> out;
  for (;;) {
    Result<bool> row = s.step("list events");
    if (!row.ok()) return row.error();
    if (!*row) break;
    Event e;
    e.id = s.i64(0);
    e.session_id = s.opt_i64(1);
    e.time_ms = s.i64(2);
    e.type = s.text(3);
    e.payload_json = s.text(4);
    out.push_back(std::move(e));
  }
  return out;
}

class PgEvents final : public EventLog {
 public:
  explicit PgEvents(Db& db) : db_(db) {}

  Result<std::int64_t> append(const NewEvent& e) override {
    GL_TRY(check_opt_id("session_id", e.session_id));
    GL_TRY(check_token("type", e.type, kMaxEventType));
    GL_TRY(check_json("payload_json", e.payload_json, kMaxEventPayload));
    GL_LOCK(db_);
    return db_.write("append event", [&]() -> Result<std::int64_t> {
      // One appender at a time until COMMIT (across processes): ids come
      // from the sequence in commit order, so a reader paging by id never
      // sees a later id before an earlier one commits.
      {
        PG_PREPARE(l, db_, "SELECT pg_advisory_xact_lock(?, 0)");
        l.bind(1, static_cast<std::int64_t>(kLockClassEvents));
        GL_TRY(l.run("lock the event log"));
      }
      PG_PREPARE(s, db_,
                 "INSERT INTO events(session_id, time_ms, type, payload_json) VALUES(?,?,?,?)");
      s.bind(1, e.session_id).bind(2, e.time_ms).bind(3, e.type).bind(4, e.payload_json);
      if (Status st = s.run("append event"); !st.ok()) {
        Error err = st.error();
        if (err.code == "not_found") {
          err.message = "session does not exist";
          err.field = "session_id";
        }
        return err;
      }
      return db_.last_insert_id();
    });
  }

  Result<std::vector<Event>> list_session(std::int64_t session_id, std::int64_t after_id,
                                          std::int64_t limit) override {
    GL_TRY(check_limit(limit));
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT id, session_id, time_ms, type, payload_json FROM events "
               "WHERE session_id = ? AND id > ? ORDER BY id LIMIT ?");
    s.bind(1, session_id).bind(2, after_id).bind(3, limit);
    return read_events(s);
  }

  Result<std::vector<Event>> list_study(std::int64_t study_id, std::int64_t after_id,
                                        std::int64_t limit) override {
    GL_TRY(check_limit(limit));
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT e.id, e.session_id, e.time_ms, e.type, e.payload_json FROM events e "
               "JOIN participant_sessions p ON p.id = e.session_id "
               "WHERE p.study_id = ? AND e.id > ? ORDER BY e.id LIMIT ?");
    s.bind(1, study_id).bind(2, after_id).bind(3, limit);
    return read_events(s);
  }

 private:
  Db& db_;
};

}  // namespace

std::unique_ptr<SessionRepository> make_session_repository(Db& db) {
  return std::make_unique<PgSessions>(db);
}
std::unique_ptr<EventLog> make_event_log(Db& db) {
  return std::make_unique<PgEvents>(db);
}

}  // namespace grasplab::storage::detail::pg
