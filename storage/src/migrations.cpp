// The schema, as an append-only list of migrations. Migration N is never
// edited once released: schema changes are new entries at the end.
#include "migrations.hpp"

#include <chrono>

namespace grasplab::storage::detail {
namespace {

// v1: accounts, studies, scheduling, sessions, event log.
constexpr const char* kV1 = R"SQL(
CREATE TABLE users(
  id INTEGER PRIMARY KEY,
  email TEXT COLLATE NOCASE UNIQUE,
  username TEXT NOT NULL COLLATE NOCASE UNIQUE,
  role TEXT NOT NULL CHECK (role IN ('participant','researcher','admin')),
  password_hash TEXT,
  anonymous INTEGER NOT NULL DEFAULT 0 CHECK (anonymous IN (0,1)),
  disabled INTEGER NOT NULL DEFAULT 0 CHECK (disabled IN (0,1)),
  created_at_ms INTEGER NOT NULL);

CREATE TABLE auth_sessions(
  token_hash TEXT PRIMARY KEY,
  user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
  created_at_ms INTEGER NOT NULL,
  expires_at_ms INTEGER NOT NULL,
  csrf_secret TEXT NOT NULL);
CREATE INDEX auth_sessions_user ON auth_sessions(user_id);

CREATE TABLE password_resets(
  token_hash TEXT PRIMARY KEY,
  user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
  created_at_ms INTEGER NOT NULL,
  expires_at_ms INTEGER NOT NULL,
  used_at_ms INTEGER);

CREATE TABLE studies(
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  description TEXT NOT NULL DEFAULT '',
  start_ms INTEGER,
  end_ms INTEGER,
  session_length_s INTEGER NOT NULL DEFAULT 1200 CHECK (session_length_s > 0),
  repeatable INTEGER NOT NULL DEFAULT 0,
  anonymous_allowed INTEGER NOT NULL DEFAULT 0,
  status TEXT NOT NULL CHECK (status IN ('draft','active','closed')),
  created_by INTEGER REFERENCES users(id) ON DELETE SET NULL,
  created_at_ms INTEGER NOT NULL);

CREATE TABLE conditions(
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id) ON DELETE CASCADE,
  name TEXT NOT NULL,
  feedback_level TEXT NOT NULL CHECK (feedback_level IN ('none','score','full')),
  interface_layout TEXT NOT NULL,
  UNIQUE (study_id, name));

CREATE TABLE condition_assignments(
  study_id INTEGER NOT NULL REFERENCES studies(id) ON DELETE CASCADE,
  user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
  condition_id INTEGER NOT NULL REFERENCES conditions(id) ON DELETE CASCADE,
  assigned_at_ms INTEGER NOT NULL,
  PRIMARY KEY (study_id, user_id));
CREATE INDEX condition_assignments_condition ON condition_assignments(condition_id);

CREATE TABLE environments(
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  object_set TEXT NOT NULL,
  seed INTEGER NOT NULL,
  scene_state_json TEXT,
  scene_version INTEGER NOT NULL DEFAULT 0,
  created_at_ms INTEGER NOT NULL,
  updated_at_ms INTEGER NOT NULL);

CREATE TABLE slots(
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id) ON DELETE CASCADE,
  environment_id INTEGER REFERENCES environments(id) ON DELETE SET NULL,
  start_ms INTEGER NOT NULL,
  end_ms INTEGER NOT NULL,
  capacity INTEGER NOT NULL DEFAULT 1 CHECK (capacity >= 1),
  CHECK (end_ms > start_ms));
CREATE INDEX slots_study_start ON slots(study_id, start_ms);

CREATE TABLE appointments(
  id INTEGER PRIMARY KEY,
  slot_id INTEGER NOT NULL REFERENCES slots(id),
  user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
  booked_at_ms INTEGER NOT NULL,
  UNIQUE (slot_id, user_id));
CREATE INDEX appointments_user ON appointments(user_id);

CREATE TABLE participant_links(
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id) ON DELETE CASCADE,
  token_hash TEXT NOT NULL UNIQUE,
  created_at_ms INTEGER NOT NULL,
  expires_at_ms INTEGER,
  used_at_ms INTEGER,
  user_id INTEGER REFERENCES users(id) ON DELETE SET NULL,
  completion_code TEXT);
CREATE INDEX participant_links_study ON participant_links(study_id);

CREATE TABLE queue_entries(
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id) ON DELETE CASCADE,
  user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
  joined_at_ms INTEGER NOT NULL,
  status TEXT NOT NULL CHECK (status IN ('waiting','assigned','left')),
  environment_id INTEGER REFERENCES environments(id) ON DELETE SET NULL,
  assigned_at_ms INTEGER,
  left_at_ms INTEGER);
CREATE UNIQUE INDEX queue_entries_one_waiting ON queue_entries(study_id, user_id)
  WHERE status = 'waiting';
CREATE INDEX queue_entries_study_status ON queue_entries(study_id, status, id);

CREATE TABLE participant_sessions(
  id INTEGER PRIMARY KEY,
  user_id INTEGER NOT NULL REFERENCES users(id),
  study_id INTEGER NOT NULL REFERENCES studies(id),
  condition_id INTEGER NOT NULL REFERENCES conditions(id),
  environment_id INTEGER NOT NULL REFERENCES environments(id),
  slot_id INTEGER REFERENCES slots(id) ON DELETE SET NULL,
  link_id INTEGER REFERENCES participant_links(id) ON DELETE SET NULL,
  started_at_ms INTEGER NOT NULL,
  ended_at_ms INTEGER,
  status TEXT NOT NULL CHECK (status IN ('active','completed','aborted')),
  score INTEGER NOT NULL DEFAULT 0,
  completion_code TEXT,
  successful_pickups INTEGER NOT NULL DEFAULT 0,
  failed_pickups INTEGER NOT NULL DEFAULT 0,
  successful_placements INTEGER NOT NULL DEFAULT 0,
  failed_placements INTEGER NOT NULL DEFAULT 0);
CREATE INDEX participant_sessions_study ON participant_sessions(study_id, started_at_ms, id);
CREATE INDEX participant_sessions_user ON participant_sessions(user_id);

CREATE TABLE events(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  session_id INTEGER REFERENCES participant_sessions(id),
  time_ms INTEGER NOT NULL,
  type TEXT NOT NULL,
  payload_json TEXT NOT NULL);
CREATE INDEX events_session ON events(session_id, id);
CREATE TRIGGER events_append_only_update BEFORE UPDATE ON events
  BEGIN SELECT RAISE(ABORT, 'the event log is append-only'); END;
CREATE TRIGGER events_append_only_delete BEFORE DELETE ON events
  BEGIN SELECT RAISE(ABORT, 'the event log is append-only'); END;
)SQL";

// v2: demonstrations and their simulation ground truth (own table). Blob
// columns come last so listings do not read through them.
constexpr const char* kV2 = R"SQL(
CREATE TABLE demonstrations(
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES participant_sessions(id),
  user_id INTEGER NOT NULL REFERENCES users(id),
  study_id INTEGER NOT NULL REFERENCES studies(id),
  condition_id INTEGER NOT NULL REFERENCES conditions(id),
  environment_id INTEGER NOT NULL REFERENCES environments(id),
  time_ms INTEGER NOT NULL,
  label TEXT,
  arm TEXT NOT NULL CHECK (arm IN ('left','right')),
  pose_frame TEXT NOT NULL,
  px REAL NOT NULL, py REAL NOT NULL, pz REAL NOT NULL,
  qw REAL NOT NULL, qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL,
  point_count INTEGER NOT NULL,
  image_bytes INTEGER NOT NULL,
  left_pressure BLOB NOT NULL,
  right_pressure BLOB NOT NULL,
  cloud BLOB NOT NULL,
  head_image BLOB NOT NULL);
CREATE INDEX demonstrations_study ON demonstrations(study_id, id);
CREATE INDEX demonstrations_session ON demonstrations(session_id, id);
CREATE INDEX demonstrations_label ON demonstrations(label);

CREATE TABLE demonstration_ground_truth(
  demonstration_id INTEGER PRIMARY KEY REFERENCES demonstrations(id) ON DELETE CASCADE,
  object_id TEXT NOT NULL,
  object_name TEXT NOT NULL,
  pose_frame TEXT NOT NULL,
  px REAL NOT NULL, py REAL NOT NULL, pz REAL NOT NULL,
  qw REAL NOT NULL, qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL);
)SQL";

// v3: the learning core's results.
constexpr const char* kV3 = R"SQL(
CREATE TABLE learning_runs(
  id INTEGER PRIMARY KEY,
  kind TEXT NOT NULL,
  parameters_json TEXT NOT NULL,
  status TEXT NOT NULL CHECK (status IN ('queued','running','succeeded','failed','cancelled')),
  created_at_ms INTEGER NOT NULL,
  started_at_ms INTEGER,
  finished_at_ms INTEGER,
  report_text TEXT NOT NULL DEFAULT '',
  report_blob BLOB);

CREATE TABLE object_models(
  id INTEGER PRIMARY KEY,
  label TEXT NOT NULL,
  parent_run_id INTEGER REFERENCES learning_runs(id) ON DELETE SET NULL,
  metadata_json TEXT NOT NULL,
  point_count INTEGER NOT NULL,
  created_at_ms INTEGER NOT NULL,
  updated_at_ms INTEGER NOT NULL,
  cloud BLOB NOT NULL);
CREATE INDEX object_models_label ON object_models(label);

CREATE TABLE model_grasps(
  id INTEGER PRIMARY KEY,
  model_id INTEGER NOT NULL REFERENCES object_models(id) ON DELETE CASCADE,
  arm TEXT NOT NULL CHECK (arm IN ('left','right')),
  pose_frame TEXT NOT NULL,
  px REAL NOT NULL, py REAL NOT NULL, pz REAL NOT NULL,
  qw REAL NOT NULL, qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL,
  attempts INTEGER NOT NULL DEFAULT 0 CHECK (attempts >= 0),
  successes INTEGER NOT NULL DEFAULT 0 CHECK (successes >= 0 AND successes <= attempts),
  source_demonstration_id INTEGER REFERENCES demonstrations(id) ON DELETE SET NULL);
CREATE INDEX model_grasps_model ON model_grasps(model_id);

CREATE TABLE merge_pairs(
  id INTEGER PRIMARY KEY,
  a_kind TEXT NOT NULL CHECK (a_kind IN ('demonstration','model')),
  a_demonstration_id INTEGER REFERENCES demonstrations(id) ON DELETE SET NULL,
  a_model_id INTEGER REFERENCES object_models(id) ON DELETE SET NULL,
  b_kind TEXT NOT NULL CHECK (b_kind IN ('demonstration','model')),
  b_demonstration_id INTEGER REFERENCES demonstrations(id) ON DELETE SET NULL,
  b_model_id INTEGER REFERENCES object_models(id) ON DELETE SET NULL,
  metrics_json TEXT NOT NULL,
  label TEXT NOT NULL CHECK (label IN ('unknown','yes','no')),
  source TEXT NOT NULL CHECK (source IN ('researcher','simulation')),
  created_at_ms INTEGER NOT NULL,
  updated_at_ms INTEGER NOT NULL);
CREATE INDEX merge_pairs_label ON merge_pairs(label, id);
)SQL";

// v4: keyset paging of a study's sessions by id uses an index.
constexpr const char* kV4 = R"SQL(
CREATE INDEX participant_sessions_study_id ON participant_sessions(study_id, id);
)SQL";

// v5: merge pairs keep the registration's transform of cloud b onto cloud a
// (pose columns, NULL on older rows: the merge page then says it overlays the
// clouds at their centroids).
constexpr const char* kV5 = R"SQL(
ALTER TABLE merge_pairs ADD COLUMN b_to_a_frame TEXT;
ALTER TABLE merge_pairs ADD COLUMN b_to_a_px REAL;
ALTER TABLE merge_pairs ADD COLUMN b_to_a_py REAL;
ALTER TABLE merge_pairs ADD COLUMN b_to_a_pz REAL;
ALTER TABLE merge_pairs ADD COLUMN b_to_a_qw REAL;
ALTER TABLE merge_pairs ADD COLUMN b_to_a_qx REAL;
ALTER TABLE merge_pairs ADD COLUMN b_to_a_qy REAL;
ALTER TABLE merge_pairs ADD COLUMN b_to_a_qz REAL;
)SQL";

// v6: crowd platforms and screening: per-study platform settings, the open
// link token, and a participant record per (study, user) with the platform
// ids and the consent decision.
constexpr const char* kV6 = R"SQL(
ALTER TABLE studies ADD COLUMN platform TEXT NOT NULL DEFAULT 'none'
  CHECK (platform IN ('none','prolific','mturk','generic'));
ALTER TABLE studies ADD COLUMN completion_redirect TEXT NOT NULL DEFAULT '';
ALTER TABLE studies ADD COLUMN repeat_rule TEXT NOT NULL DEFAULT 'resume'
  CHECK (repeat_rule IN ('resume','refuse','allow'));
ALTER TABLE studies ADD COLUMN consent_text TEXT NOT NULL DEFAULT '';
ALTER TABLE studies ADD COLUMN open_token TEXT;
CREATE UNIQUE INDEX studies_open_token ON studies(open_token);

CREATE TABLE study_participants(
  study_id INTEGER NOT NULL REFERENCES studies(id) ON DELETE CASCADE,
  user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
  platform TEXT NOT NULL CHECK (platform IN ('none','prolific','mturk','generic')),
  platform_pid TEXT,
  platform_study_id TEXT,
  platform_session_id TEXT,
  attempt INTEGER NOT NULL DEFAULT 1 CHECK (attempt >= 1),
  consent TEXT NOT NULL DEFAULT 'pending' CHECK (consent IN ('pending','accepted','declined')),
  consent_at_ms INTEGER,
  created_at_ms INTEGER NOT NULL,
  PRIMARY KEY (study_id, user_id));
CREATE UNIQUE INDEX study_participants_pid ON study_participants(study_id, platform_pid, attempt);
CREATE INDEX study_participants_user ON study_participants(user_id);
)SQL";

// v7: the object library (researchers' own objects, immutable versions with
// their files and preview images) and named object sets.
constexpr const char* kV7 = R"SQL(
CREATE TABLE library_objects(
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  version INTEGER NOT NULL CHECK (version >= 1),
  description_file TEXT NOT NULL,
  description_json TEXT NOT NULL,
  extent_x REAL NOT NULL, extent_y REAL NOT NULL, extent_z REAL NOT NULL,
  mass_kg REAL NOT NULL,
  hull_count INTEGER NOT NULL,
  total_bytes INTEGER NOT NULL,
  created_by INTEGER REFERENCES users(id) ON DELETE SET NULL,
  created_at_ms INTEGER NOT NULL,
  UNIQUE (name, version));

CREATE TABLE library_object_files(
  object_id INTEGER NOT NULL REFERENCES library_objects(id) ON DELETE CASCADE,
  path TEXT NOT NULL,
  bytes BLOB NOT NULL,
  PRIMARY KEY (object_id, path));

CREATE TABLE library_object_previews(
  object_id INTEGER NOT NULL REFERENCES library_objects(id) ON DELETE CASCADE,
  n INTEGER NOT NULL CHECK (n >= 0),
  png BLOB NOT NULL,
  PRIMARY KEY (object_id, n));

CREATE TABLE object_sets(
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  created_by INTEGER REFERENCES users(id) ON DELETE SET NULL,
  created_at_ms INTEGER NOT NULL);

CREATE TABLE object_set_members(
  set_id INTEGER NOT NULL REFERENCES object_sets(id) ON DELETE CASCADE,
  position INTEGER NOT NULL CHECK (position >= 0),
  builtin TEXT,
  object_id INTEGER REFERENCES library_objects(id),
  PRIMARY KEY (set_id, position),
  CHECK ((builtin IS NULL) <> (object_id IS NULL)));
CREATE INDEX object_set_members_object ON object_set_members(object_id);
)SQL";

// v8: an object set may ask for varied resting poses (docs/object-description.md
// "Resting poses"); 0 = every object upright as it was described.
constexpr const char* kV8 = R"SQL(
ALTER TABLE object_sets ADD COLUMN varied_poses INTEGER NOT NULL DEFAULT 0
  CHECK (varied_poses IN (0, 1));
)SQL";

// v9: the participants' camera stream limits a study sets (a JSON object;
// '{}' = the server's).
constexpr const char* kV9 = R"SQL(
ALTER TABLE studies ADD COLUMN stream_limits_json TEXT NOT NULL DEFAULT '{}';
)SQL";

// v10: leases of environments to lab nodes (several nodes on one database).
constexpr const char* kV10 = R"SQL(
CREATE TABLE environment_leases (
  environment_id INTEGER PRIMARY KEY REFERENCES environments(id) ON DELETE CASCADE,
  node TEXT NOT NULL,
  node_url TEXT NOT NULL,
  instance TEXT NOT NULL,
  epoch INTEGER NOT NULL CHECK (epoch >= 1),
  acquired_at_ms INTEGER NOT NULL,
  expires_at_ms INTEGER NOT NULL
);
)SQL";

struct Migration {
  int version;
  const char* name;
  const char* sql;
};

constexpr Migration kMigrations[] = {
    {1, "accounts, studies, scheduling, sessions, event log", kV1},
    {2, "demonstrations and ground truth", kV2},
    {3, "object models, grasps, merge pairs, learning runs", kV3},
    {4, "index sessions by study and id", kV4},
    {5, "merge pairs keep the registration's transform", kV5},
    {6, "crowd platforms, open links, participant records with consent", kV6},
    {7, "object library and object sets", kV7},
    {8, "object sets with varied resting poses", kV8},
    {9, "study stream limits", kV9},
    {10, "environment leases of lab nodes", kV10},
};
static_assert(std::size(kMigrations) == 10, "kSchemaVersion in sqlite_store.hpp must match");

std::int64_t now_ms() {
  using namespace std::chrono;
  return duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
}

}  // namespace

int known_schema_version() {
  return static_cast<int>(std::size(kMigrations));
}

Result<int> current_version(Db& db) {
  Result<Stmt> st = db.prepare(
      "SELECT count(*) FROM sqlite_master WHERE type='table' AND name='schema_migrations'");
  if (!st.ok()) return st.error();
  Result<bool> row = st->step("read schema version");
  if (!row.ok()) return row.error();
  if (st->i64(0) == 0) return 0;
  Result<Stmt> v = db.prepare("SELECT coalesce(max(version), 0) FROM schema_migrations");
  if (!v.ok()) return v.error();
  Result<bool> r = v->step("read schema version");
  if (!r.ok()) return r.error();
  return static_cast<int>(v->i64(0));
}

Status migrate(Db& db, int target) {
  // One write transaction for the whole upgrade: concurrent openers wait
  // on the lock, then see the migrations already applied.
  return db.write("apply migrations", [&]() -> Status {
    if (Status st = db.exec(
            "CREATE TABLE IF NOT EXISTS schema_migrations("
            "version INTEGER PRIMARY KEY, name TEXT NOT NULL, applied_at_ms INTEGER NOT NULL)",
            "create schema_migrations");
        !st.ok())
      return st;
    Result<int> cur = current_version(db);
    if (!cur.ok()) return cur.error();
    if (*cur > known_schema_version())
      return make_error("conflict", "database schema version " + std::to_string(*cur) +
                                        " is newer than this grasplab (" +
                                        std::to_string(known_schema_version()) + ")");
    for (const Migration& m : kMigrations) {
      if (m.version <= *cur || m.version > target) continue;
      if (Status st = db.exec(m.sql, "migration " + std::to_string(m.version)); !st.ok()) return st;
      Result<Stmt> ins =
          db.prepare("INSERT INTO schema_migrations(version, name, applied_at_ms) VALUES(?,?,?)");
      if (!ins.ok()) return ins.error();
      ins->bind(1, m.version).bind(2, m.name).bind(3, now_ms());
      if (Status st = ins->run("record migration"); !st.ok()) return st;
    }
    return ok_status();
  });
}

}  // namespace grasplab::storage::detail
