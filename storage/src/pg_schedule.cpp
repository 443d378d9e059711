// PostgreSQL repositories: slots, appointments, participant links, walk-in queue.
#include <string>

#include "pg_repos.hpp"
#include "validate.hpp"

namespace grasplab::storage::detail::pg {
namespace {

constexpr const char* kSlotSelect =
    "SELECT s.id, s.study_id, s.environment_id, s.start_ms, s.end_ms, s.capacity, "
    "(SELECT count(*) FROM appointments a WHERE a.slot_id = s.id) FROM slots s";

Slot read_slot(Stmt& s) {
  Slot t;
  t.id = s.i64(0);
  t.study_id = s.i64(1);
  t.environment_id = s.opt_i64(2);
  t.start_ms = s.i64(3);
  t.end_ms = s.i64(4);
  t.capacity = s.i64(5);
  t.booked = s.i64(6);
  return t;
}

Appointment read_appointment(Stmt& s, int c = 0) {
  Appointment a;
  a.id = s.i64(c);
  a.slot_id = s.i64(c + 1);
  a.user_id = s.i64(c + 2);
  a.booked_at_ms = s.i64(c + 3);
  return a;
}

constexpr const char* kLinkCols =
    "id, study_id, token_hash, created_at_ms, expires_at_ms, used_at_ms, user_id, completion_code";

ParticipantLink read_link(Stmt& s) {
  ParticipantLink l;
  l.id = s.i64(0);
  l.study_id = s.i64(1);
  l.token_hash = s.text(2);
  l.created_at_ms = s.i64(3);
  l.expires_at_ms = s.opt_i64(4);
  l.used_at_ms = s.opt_i64(5);
  l.user_id = s.opt_i64(6);
  l.completion_code = s.opt_text(7);
  return l;
}

constexpr const char* kQueueCols =
    "id, study_id, user_id, joined_at_ms, status, environment_id, assigned_at_ms, left_at_ms";

Result<QueueEntry> read_queue(Stmt& s) {
  QueueEntry q;
  q.id = s.i64(0);
  q.study_id = s.i64(1);
  q.user_id = s.i64(2);
  q.joined_at_ms = s.i64(3);
  Result<QueueStatus> st = parse_queue_status(s.text(4));
  if (!st.ok()) return make_error("corrupt", "stored queue status is invalid");
  q.status = *st;
  q.environment_id = s.opt_i64(5);
  q.assigned_at_ms = s.opt_i64(6);
  q.left_at_ms = s.opt_i64(7);
  return q;
}

std::string sql(const char* select, const char* tail) {
  return std::string(select) + tail;
}
std::string cols_sql(const char* pre, const char* cols, const char* post) {
  return std::string(pre) + cols + post;
}

class PgSchedule final : public ScheduleRepository {
 public:
  explicit PgSchedule(Db& db) : db_(db) {}

  Result<Slot> create_slot(const NewSlot& n) override {
    GL_TRY(check_id("study_id", n.study_id));
    GL_TRY(check_opt_id("environment_id", n.environment_id));
    GL_TRY(check_range("capacity", n.capacity, 1, kMaxSlotCapacity));
    if (n.end_ms <= n.start_ms)
      return make_error("invalid_argument", "end_ms must be after start_ms", "end_ms");
    if (n.end_ms - n.start_ms > kMaxSlotLengthMs)
      return make_error("invalid_argument", "a slot may last at most 24 hours", "end_ms");
    GL_LOCK(db_);
    return db_.write("create slot", [&]() -> Result<Slot> {
      PG_PREPARE(s, db_,
                 "INSERT INTO slots(study_id, environment_id, start_ms, end_ms, capacity) "
                 "VALUES(?,?,?,?,?)");
      s.bind(1, n.study_id).bind(2, n.environment_id).bind(3, n.start_ms).bind(4, n.end_ms);
      s.bind(5, n.capacity);
      if (Status st = s.run("create slot"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") e.message = "the study or environment does not exist";
        return e;
      }
      return slot_locked(db_.last_insert_id());
    });
  }

  Result<Slot> get_slot(std::int64_t id) override {
    GL_LOCK(db_);
    return slot_locked(id);
  }

  Result<std::vector<Slot>> list_slots(std::int64_t study_id, std::int64_t from_ms,
                                       std::int64_t to_ms) override {
    GL_LOCK(db_);
    static const std::string q =
        sql(kSlotSelect,
            " WHERE s.study_id = ? AND s.end_ms > ? AND s.start_ms < ? ORDER BY s.start_ms, s.id");
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, study_id).bind(2, from_ms).bind(3, to_ms);
    std::vector<Slot> out;
    for (;;) {
      Result<bool> row = s.step("list slots");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.push_back(read_slot(s));
    }
    return out;
  }

  Status delete_slot(std::int64_t id) override {
    GL_LOCK(db_);
    return db_.write("delete slot", [&]() -> Status {
      GL_TRY(lock_slot(id));
      Result<Slot> slot = slot_locked(id);
      if (!slot.ok()) return slot.error();
      if (slot->booked > 0)
        return make_error("conflict", "the slot has appointments; cancel them first", "slot_id");
      PG_PREPARE(s, db_, "DELETE FROM slots WHERE id = ?");
      s.bind(1, id);
      return s.run("delete slot");
    });
  }

  Result<Appointment> book_slot(std::int64_t slot_id, std::int64_t user_id,
                                std::int64_t now_ms) override {
    GL_TRY(check_id("slot_id", slot_id));
    GL_TRY(check_id("user_id", user_id));
    GL_LOCK(db_);
    // The slot's row lock (FOR NO KEY UPDATE, held to COMMIT) serialises
    // bookers of one slot in every process; the count is read after it.
    return db_.write("book slot", [&]() -> Result<Appointment> {
      GL_TRY(lock_slot(slot_id));
      Result<Slot> slot = slot_locked(slot_id);
      if (!slot.ok()) return slot.error();
      if (slot->booked >= slot->capacity)
        return make_error("conflict", "slot " + std::to_string(slot_id) + " is fully booked",
                          "slot_id");
      PG_PREPARE(s, db_, "INSERT INTO appointments(slot_id, user_id, booked_at_ms) VALUES(?,?,?)");
      s.bind(1, slot_id).bind(2, user_id).bind(3, now_ms);
      if (Status st = s.run("book slot"); !st.ok()) {
        Error e = st.error();
        if (e.code == "conflict") {
          e.message = "the user already booked this slot";
          e.field = "slot_id";
        } else if (e.code == "not_found") {
          e.message = "user " + std::to_string(user_id) + " does not exist";
          e.field = "user_id";
        }
        return e;
      }
      Appointment a;
      a.id = db_.last_insert_id();
      a.slot_id = slot_id;
      a.user_id = user_id;
      a.booked_at_ms = now_ms;
      return a;
    });
  }

  Status cancel_appointment(std::int64_t appointment_id) override {
    GL_LOCK(db_);
    return db_.write("cancel appointment", [&]() -> Status {
      PG_PREPARE(s, db_, "DELETE FROM appointments WHERE id = ?");
      s.bind(1, appointment_id);
      GL_TRY(s.run("cancel appointment"));
      if (db_.changes() == 0)
        return not_found("appointment " + std::to_string(appointment_id) + " does not exist");
      return ok_status();
    });
  }

  Result<std::vector<Appointment>> appointments_of_slot(std::int64_t slot_id) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT id, slot_id, user_id, booked_at_ms FROM appointments WHERE slot_id = ? "
               "ORDER BY id");
    s.bind(1, slot_id);
    return appointments(s);
  }

  Result<std::vector<Appointment>> appointments_of_user(std::int64_t user_id) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT id, slot_id, user_id, booked_at_ms FROM appointments WHERE user_id = ? "
               "ORDER BY id");
    s.bind(1, user_id);
    return appointments(s);
  }

  Result<std::pair<Appointment, Slot>> current_appointment(std::int64_t study_id,
                                                           std::int64_t user_id,
                                                           std::int64_t now_ms) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT a.id, a.slot_id, a.user_id, a.booked_at_ms FROM appointments a "
               "JOIN slots s ON s.id = a.slot_id WHERE a.user_id = ? AND s.study_id = ? "
               "AND s.start_ms <= ? AND ? < s.end_ms ORDER BY s.start_ms LIMIT 1");
    s.bind(1, user_id).bind(2, study_id).bind(3, now_ms).bind(4, now_ms);
    Result<bool> row = s.step("current appointment");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("the user has no slot in this study at this time");
    Appointment a = read_appointment(s);
    Result<Slot> slot = slot_locked(a.slot_id);
    if (!slot.ok()) return slot.error();
    return std::make_pair(a, *slot);
  }

  Result<ParticipantLink> create_link(std::int64_t study_id, const std::string& token_hash,
                                      std::int64_t now_ms,
                                      std::optional<std::int64_t> expires_at_ms) override {
    GL_TRY(check_id("study_id", study_id));
    GL_TRY(check_text("token_hash", token_hash, 1, kMaxTokenHash));
    if (expires_at_ms && *expires_at_ms <= now_ms)
      return make_error("invalid_argument", "expires_at_ms must be in the future", "expires_at_ms");
    GL_LOCK(db_);
    return db_.write("create participant link", [&]() -> Result<ParticipantLink> {
      PG_PREPARE(s, db_,
                 "INSERT INTO participant_links(study_id, token_hash, created_at_ms, "
                 "expires_at_ms) VALUES(?,?,?,?)");
      s.bind(1, study_id).bind(2, token_hash).bind(3, now_ms).bind(4, expires_at_ms);
      if (Status st = s.run("create participant link"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") {
          e.message = "study " + std::to_string(study_id) + " does not exist";
          e.field = "study_id";
        }
        return e;
      }
      return link_by_id(db_.last_insert_id());
    });
  }

  Result<ParticipantLink> claim_link(const std::string& token_hash,
                                     std::optional<std::int64_t> user_id,
                                     std::int64_t now_ms) override {
    GL_TRY(check_opt_id("user_id", user_id));
    GL_LOCK(db_);
    return db_.write("claim participant link", [&]() -> Result<ParticipantLink> {
      // The conditional UPDATE is the claim: only one connection can move
      // used_at_ms from NULL to a time.
      PG_PREPARE(u, db_,
                 "UPDATE participant_links SET used_at_ms = ?, user_id = coalesce(?, user_id) "
                 "WHERE token_hash = ? AND used_at_ms IS NULL "
                 "AND (expires_at_ms IS NULL OR expires_at_ms > ?)");
      u.bind(1, now_ms).bind(2, user_id).bind(3, token_hash).bind(4, now_ms);
      GL_TRY(u.run("claim participant link"));
      const bool claimed = db_.changes() == 1;
      static const std::string q =
          cols_sql("SELECT ", kLinkCols, " FROM participant_links WHERE token_hash = ?");
      PG_PREPARE(s, db_, q.c_str());
      s.bind(1, token_hash);
      Result<bool> row = s.step("read participant link");
      if (!row.ok()) return row.error();
      if (!*row) return not_found("participant link does not exist");
      ParticipantLink l = read_link(s);
      if (claimed) return l;
      if (l.used_at_ms) return make_error("conflict", "participant link was already used", "token");
      return not_found("participant link has expired");
    });
  }

  Status set_link_user(std::int64_t link_id, std::int64_t user_id) override {
    GL_TRY(check_id("user_id", user_id));
    GL_LOCK(db_);
    return db_.write("set link user", [&]() -> Status {
      PG_PREPARE(s, db_, "UPDATE participant_links SET user_id = ? WHERE id = ?");
      s.bind(1, user_id).bind(2, link_id);
      GL_TRY(s.run("set link user"));
      if (db_.changes() == 0) return not_found("participant link does not exist");
      return ok_status();
    });
  }

  Status set_link_completion_code(std::int64_t link_id, const std::string& code) override {
    GL_TRY(check_text("completion_code", code, 1, kMaxCompletionCode));
    GL_LOCK(db_);
    return db_.write("set completion code", [&]() -> Status {
      PG_PREPARE(s, db_, "UPDATE participant_links SET completion_code = ? WHERE id = ?");
      s.bind(1, code).bind(2, link_id);
      GL_TRY(s.run("set completion code"));
      if (db_.changes() == 0) return not_found("participant link does not exist");
      return ok_status();
    });
  }

  Result<std::vector<ParticipantLink>> list_links(std::int64_t study_id) override {
    GL_LOCK(db_);
    static const std::string q =
        cols_sql("SELECT ", kLinkCols, " FROM participant_links WHERE study_id = ? ORDER BY id");
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, study_id);
    std::vector<ParticipantLink> out;
    for (;;) {
      Result<bool> row = s.step("list participant links");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.push_back(read_link(s));
    }
    return out;
  }

  Result<QueueEntry> join_queue(std::int64_t study_id, std::int64_t user_id,
                                std::int64_t now_ms) override {
    GL_TRY(check_id("study_id", study_id));
    GL_TRY(check_id("user_id", user_id));
    GL_LOCK(db_);
    return db_.write("join queue", [&]() -> Result<QueueEntry> {
      PG_PREPARE(s, db_,
                 "INSERT INTO queue_entries(study_id, user_id, joined_at_ms, status) "
                 "VALUES(?,?,?,'waiting')");
      s.bind(1, study_id).bind(2, user_id).bind(3, now_ms);
      if (Status st = s.run("join queue"); !st.ok()) {
        Error e = st.error();
        if (e.code == "conflict") {
          e.message = "the user is already waiting in this study's queue";
          e.field = "user_id";
        } else if (e.code == "not_found") {
          e.message = "the study or user does not exist";
        }
        return e;
      }
      return queue_locked(db_.last_insert_id());
    });
  }

  Result<QueueEntry> get_queue_entry(std::int64_t entry_id) override {
    GL_LOCK(db_);
    return queue_locked(entry_id);
  }

  Result<std::int64_t> queue_position(std::int64_t entry_id) override {
    GL_LOCK(db_);
    Result<QueueEntry> e = queue_locked(entry_id);
    if (!e.ok()) return e.error();
    if (e->status != QueueStatus::waiting) return not_found("the queue entry is not waiting");
    PG_PREPARE(s, db_,
               "SELECT count(*) FROM queue_entries WHERE study_id = ? AND status = 'waiting' "
               "AND id < ?");
    s.bind(1, e->study_id).bind(2, entry_id);
    Result<bool> row = s.step("queue position");
    if (!row.ok()) return row.error();
    return s.i64(0);
  }

  Result<std::vector<QueueEntry>> waiting_entries(std::int64_t study_id) override {
    GL_LOCK(db_);
    static const std::string q =
        cols_sql("SELECT ", kQueueCols,
                 " FROM queue_entries WHERE study_id = ? AND status = 'waiting' ORDER BY id");
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, study_id);
    std::vector<QueueEntry> out;
    for (;;) {
      Result<bool> row = s.step("list queue");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<QueueEntry> e = read_queue(s);
      if (!e.ok()) return e.error();
      out.push_back(std::move(*e));
    }
    return out;
  }

  Result<QueueEntry> assign_next(std::int64_t study_id, std::int64_t environment_id,
                                 std::int64_t now_ms) override {
    GL_TRY(check_id("environment_id", environment_id));
    GL_LOCK(db_);
    return db_.write("assign next in queue", [&]() -> Result<QueueEntry> {
      // SKIP LOCKED: a second server handing out at the same moment takes
      // the next waiting entry instead of the same one.
      PG_PREPARE(s, db_,
                 "SELECT id FROM queue_entries WHERE study_id = ? AND status = 'waiting' "
                 "ORDER BY id LIMIT 1 FOR UPDATE SKIP LOCKED");
      s.bind(1, study_id);
      Result<bool> row = s.step("next in queue");
      if (!row.ok()) return row.error();
      if (!*row) return not_found("nobody is waiting in this study's queue");
      const std::int64_t id = s.i64(0);
      PG_PREPARE(u, db_,
                 "UPDATE queue_entries SET status = 'assigned', environment_id = ?, "
                 "assigned_at_ms = ? WHERE id = ? AND status = 'waiting'");
      u.bind(1, environment_id).bind(2, now_ms).bind(3, id);
      if (Status st = u.run("assign queue entry"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") {
          e.message = "environment " + std::to_string(environment_id) + " does not exist";
          e.field = "environment_id";
        }
        return e;
      }
      if (db_.changes() != 1) return not_found("the queue entry left before it was assigned");
      return queue_locked(id);
    });
  }

  Status leave_queue(std::int64_t entry_id, std::int64_t now_ms) override {
    GL_LOCK(db_);
    return db_.write("leave queue", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE queue_entries SET status = 'left', left_at_ms = ? WHERE id = ? AND "
                 "status = 'waiting'");
      s.bind(1, now_ms).bind(2, entry_id);
      GL_TRY(s.run("leave queue"));
      if (db_.changes() == 0) return not_found("no waiting queue entry with this id");
      return ok_status();
    });
  }

 private:
  // Row lock on the slot until COMMIT; not_found when it does not exist.
  Status lock_slot(std::int64_t id) {
    PG_PREPARE(s, db_, "SELECT id FROM slots WHERE id = ? FOR NO KEY UPDATE");
    s.bind(1, id);
    Result<bool> row = s.step("lock slot");
    if (!row.ok()) return row.error();
    if (!*row)
      return make_error("not_found", "slot " + std::to_string(id) + " does not exist", "slot_id");
    return ok_status();
  }

  Result<Slot> slot_locked(std::int64_t id) {
    static const std::string q = sql(kSlotSelect, " WHERE s.id = ?");
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read slot");
    if (!row.ok()) return row.error();
    if (!*row)
      return make_error("not_found", "slot " + std::to_string(id) + " does not exist", "slot_id");
    return read_slot(s);
  }

  static Result<std::vector<Appointment>> appointments(Stmt& s) {
    std::vector<Appointment> out;
    for (;;) {
      Result<bool> row = s.step("list appointments");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.push_back(read_appointment(s));
    }
    return out;
  }

  Result<ParticipantLink> link_by_id(std::int64_t id) {
    static const std::string q =
        cols_sql("SELECT ", kLinkCols, " FROM participant_links WHERE id = ?");
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read participant link");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("participant link does not exist");
    return read_link(s);
  }

  Result<QueueEntry> queue_locked(std::int64_t id) {
    static const std::string q =
        cols_sql("SELECT ", kQueueCols, " FROM queue_entries WHERE id = ?");
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read queue entry");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("queue entry " + std::to_string(id) + " does not exist");
    return read_queue(s);
  }

  Db& db_;
};

}  // namespace

std::unique_ptr<ScheduleRepository> make_schedule_repository(Db& db) {
  return std::make_unique<PgSchedule>(db);
}

}  // namespace grasplab::storage::detail::pg
