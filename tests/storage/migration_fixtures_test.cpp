// Upgrades from FROZEN fixtures: tests/storage/fixtures/{sqlite,postgresql}_v<N>.sql
// are text dumps of real databases at schema version N with rows in them,
// made once by tests/storage/fixtures/make_fixtures.sh and never regenerated.
// Unlike migrations_test.cpp (older schemas built by today's code), these do
// not move when an old migration is edited: each fixture is loaded into a
// fresh database, opened with open_store (which migrates it to
// kSchemaVersion), and must then hold every fixture row with its values,
// accept new rows in every table, and have exactly the schema of a database
// created fresh at the latest version.
#include <gtest/gtest.h>

#include <libpq-fe.h>
#include <sqlite3.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::Backend;
using testing::make_demo;
using testing::TempDir;
using testing::TestDb;
using Rows = std::vector<std::string>;

const std::string kFixtureDir = std::string(GRASPLAB_SOURCE_DIR) + "/tests/storage/fixtures";

std::string fixture_name(Backend b, int v) {
  return std::string(b == Backend::sqlite ? "sqlite" : "postgresql") + "_v" + std::to_string(v) +
         ".sql";
}

std::string fixture_path(Backend b, int v) {
  return kFixtureDir + "/" + fixture_name(b, v);
}

bool read_text(const std::string& path, std::string* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  *out = ss.str();
  return true;
}

// ---- raw access beside the Store --------------------------------------------

// Every row of a query, its columns joined by " | " (NULL as "NULL").
Rows sqlite_rows(const std::string& path, const std::string& sql) {
  Rows out;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "open " << path << ": " << sqlite3_errmsg(db);
    sqlite3_close(db);
    return out;
  }
  sqlite3_stmt* s = nullptr;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << sqlite3_errmsg(db) << " in " << sql;
  } else {
    while (sqlite3_step(s) == SQLITE_ROW) {
      std::string row;
      for (int i = 0; i < sqlite3_column_count(s); ++i) {
        if (i) row += " | ";
        const unsigned char* t = sqlite3_column_text(s, i);
        row += t ? reinterpret_cast<const char*>(t) : "NULL";
      }
      out.push_back(row);
    }
  }
  sqlite3_finalize(s);
  sqlite3_close(db);
  return out;
}

Rows pg_rows(const std::string& url, const std::string& sql) {
  Rows out;
  PGconn* c = PQconnectdb(url.c_str());
  if (PQstatus(c) != CONNECTION_OK) {
    ADD_FAILURE() << "connect: " << PQerrorMessage(c);
    PQfinish(c);
    return out;
  }
  PGresult* r = PQexec(c, sql.c_str());
  if (PQresultStatus(r) != PGRES_TUPLES_OK) {
    ADD_FAILURE() << PQresultErrorMessage(r) << " in " << sql;
  } else {
    for (int i = 0; i < PQntuples(r); ++i) {
      std::string row;
      for (int j = 0; j < PQnfields(r); ++j) {
        if (j) row += " | ";
        row += PQgetisnull(r, i, j) ? "NULL" : PQgetvalue(r, i, j);
      }
      out.push_back(row);
    }
  }
  PQclear(r);
  PQfinish(c);
  return out;
}

// Loads a fixture dump into the empty database of db; "" or the error.
std::string load_fixture(const TestDb& db, const std::string& sql) {
  if (db.backend() == Backend::postgresql) {
    std::string error;
    return testing::pg_exec(db.location(), sql, &error) ? "" : "PostgreSQL: " + error;
  }
  sqlite3* raw = nullptr;
  std::string error;
  if (sqlite3_open(db.sqlite_path().c_str(), &raw) != SQLITE_OK) {
    error = sqlite3_errmsg(raw);
  } else {
    char* msg = nullptr;
    if (sqlite3_exec(raw, sql.c_str(), nullptr, nullptr, &msg) != SQLITE_OK)
      error = std::string("SQLite: ") + (msg ? msg : "?");
    sqlite3_free(msg);
  }
  sqlite3_close(raw);
  return error;
}

// ---- the schema, normalised, one line per fact -------------------------------

std::string collapse_space(const std::string& s) {
  std::string out;
  bool space = false;
  for (char c : s) {
    if (c == ' ' || c == '\n' || c == '\t' || c == '\r') {
      space = true;
      continue;
    }
    if (space && !out.empty()) out += ' ';
    space = false;
    out += c;
  }
  return out;
}

Rows sqlite_schema(const std::string& path) {
  Rows out;
  // Every table, index and trigger with its SQL (whitespace collapsed) ...
  for (const std::string& r :
       sqlite_rows(path,
                   "SELECT type, name, tbl_name, coalesce(sql, '') FROM sqlite_master "
                   "WHERE name NOT LIKE 'sqlite_%' ORDER BY type, name"))
    out.push_back("object " + collapse_space(r));
  // ... and what SQLite makes of it: columns (in order, without their
  // position so one inserted column is one line of difference) with type,
  // NOT NULL, default and key position; indexes with uniqueness and
  // columns; foreign keys.
  for (const std::string& r :
       sqlite_rows(path,
                   "SELECT m.name, p.name, p.type, p.\"notnull\", coalesce(p.dflt_value, 'NULL'), "
                   "p.pk FROM sqlite_master m JOIN pragma_table_xinfo(m.name) p "
                   "WHERE m.type = 'table' AND m.name NOT LIKE 'sqlite_%' ORDER BY m.name, p.cid"))
    out.push_back("column " + r);
  for (const std::string& r :
       sqlite_rows(path,
                   "SELECT m.name, l.name, l.\"unique\", l.origin, l.partial, "
                   "(SELECT group_concat(coalesce(x.name, '<expr>') || ' ' || x.\"desc\" || ' ' || "
                   "coalesce(x.coll, ''), ', ') FROM pragma_index_xinfo(l.name) x WHERE x.key = 1) "
                   "FROM sqlite_master m JOIN pragma_index_list(m.name) l "
                   "WHERE m.type = 'table' AND m.name NOT LIKE 'sqlite_%' ORDER BY m.name, l.name"))
    out.push_back("index " + r);
  for (const std::string& r : sqlite_rows(
           path,
           "SELECT m.name, f.id, f.seq, f.\"table\", f.\"from\", coalesce(f.\"to\", 'NULL'), "
           "f.on_update, f.on_delete FROM sqlite_master m JOIN pragma_foreign_key_list(m.name) f "
           "WHERE m.type = 'table' AND m.name NOT LIKE 'sqlite_%' ORDER BY m.name, f.id, f.seq"))
    out.push_back("foreign_key " + r);
  return out;
}

Rows pg_schema(const std::string& url) {
  Rows out;
  for (const std::string& r :
       pg_rows(url,
               "SELECT table_name, column_name, data_type, is_nullable, "
               "coalesce(column_default, 'NULL'), coalesce(collation_name, ''), is_identity, "
               "coalesce(identity_generation, '') FROM information_schema.columns "
               "WHERE table_schema = 'public' ORDER BY table_name, ordinal_position"))
    out.push_back("column " + r);
  for (const std::string& r : pg_rows(url,
                                      "SELECT tablename, indexname, indexdef FROM pg_indexes "
                                      "WHERE schemaname = 'public' ORDER BY 1, 2"))
    out.push_back("index " + r);
  for (const std::string& r :
       pg_rows(url,
               "SELECT conrelid::regclass::text, conname, contype, pg_get_constraintdef(oid) "
               "FROM pg_constraint WHERE connamespace = 'public'::regnamespace ORDER BY 1, 2"))
    out.push_back("constraint " + r);
  for (const std::string& r :
       pg_rows(url,
               "SELECT tgrelid::regclass::text, tgname, pg_get_triggerdef(oid) FROM pg_trigger "
               "WHERE NOT tgisinternal ORDER BY 1, 2"))
    out.push_back("trigger " + r);
  for (const std::string& r : pg_rows(url,
                                      "SELECT proname, md5(prosrc) FROM pg_proc "
                                      "WHERE pronamespace = 'public'::regnamespace ORDER BY 1"))
    out.push_back("function " + r);
  for (const std::string& r :
       pg_rows(url,
               "SELECT collname, collprovider, collisdeterministic, coalesce(colliculocale, '') "
               "FROM pg_collation WHERE collnamespace = 'public'::regnamespace ORDER BY 1"))
    out.push_back("collation " + r);
  return out;
}

Rows schema_of(const TestDb& db) {
  return db.backend() == Backend::sqlite ? sqlite_schema(db.sqlite_path())
                                         : pg_schema(db.location());
}

// "- line" for lines only in `fresh`, "+ line" for lines only in `upgraded`.
std::string schema_diff(const Rows& fresh, const Rows& upgraded) {
  const std::multiset<std::string> a(fresh.begin(), fresh.end()),
      b(upgraded.begin(), upgraded.end());
  std::vector<std::string> only_a, only_b;
  std::set_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(only_a));
  std::set_difference(b.begin(), b.end(), a.begin(), a.end(), std::back_inserter(only_b));
  std::string out;
  for (const auto& l : only_a) out += "- (fresh only) " + l + "\n";
  for (const auto& l : only_b) out += "+ (upgraded only) " + l + "\n";
  // Same facts in another order: columns moved.
  if (out.empty() && fresh != upgraded) out = "same lines in a different order (column order?)\n";
  return out;
}

// ---- the fixture rows (make_fixtures.sh data_sql), read back -----------------

std::vector<std::uint8_t> bytes(std::initializer_list<int> v) {
  std::vector<std::uint8_t> out;
  for (int b : v) out.push_back(static_cast<std::uint8_t>(b));
  return out;
}
std::vector<std::uint8_t> bytes_of(const std::string& s) {
  return {s.begin(), s.end()};
}

void expect_pose(const Pose& p, double px, double py, double pz, double qw, double qx, double qy,
                 double qz, const std::string& frame) {
  EXPECT_DOUBLE_EQ(p.position.x, px);
  EXPECT_DOUBLE_EQ(p.position.y, py);
  EXPECT_DOUBLE_EQ(p.position.z, pz);
  EXPECT_DOUBLE_EQ(p.orientation.w, qw);
  EXPECT_DOUBLE_EQ(p.orientation.x, qx);
  EXPECT_DOUBLE_EQ(p.orientation.y, qy);
  EXPECT_DOUBLE_EQ(p.orientation.z, qz);
  EXPECT_EQ(p.frame, frame);
}

// "ok" or the error code of a result.
template <typename T>
std::string code_of(const Result<T>& r) {
  return r.ok() ? "ok" : r.error().code;
}

#define GL_GET(var, expr) \
  auto var = (expr);      \
  ASSERT_TRUE(var.ok()) << #expr << ": " << var.error().to_string();

void check_v1_rows(Store& s, int v) {
  SCOPED_TRACE("rows of version 1");
  EXPECT_EQ(s.users().count().value(), 4);
  {
    GL_GET(u, s.users().find_by_username("rhea"));
    EXPECT_EQ(u->id, 1);
    EXPECT_EQ(u->email, "rhea@example.org");
    EXPECT_EQ(u->role, Role::researcher);
    EXPECT_EQ(u->password_hash, "$argon2id$v=19$m=65536,t=3,p=1$c2FsdHNhbHQ$aGFzaGhhc2g");
    EXPECT_FALSE(u->anonymous);
    EXPECT_FALSE(u->disabled);
    EXPECT_EQ(u->created_at_ms, 1700000000000);
  }
  {
    GL_GET(u, s.users().find_by_username("PAT"));  // still case-insensitive
    EXPECT_EQ(u->id, 2);
    EXPECT_EQ(u->email, "Pat@Example.org");
    EXPECT_EQ(u->role, Role::participant);
    GL_GET(by_email, s.users().find_by_email("pat@example.ORG"));
    EXPECT_EQ(by_email->id, 2);
  }
  {
    GL_GET(u, s.users().find_by_username("anon_7f3a"));
    EXPECT_EQ(u->id, 3);
    EXPECT_FALSE(u->email.has_value());
    EXPECT_FALSE(u->password_hash.has_value());
    EXPECT_TRUE(u->anonymous);
    GL_GET(ops, s.users().find_by_username("ops"));
    EXPECT_EQ(ops->role, Role::admin);
    EXPECT_TRUE(ops->disabled);
  }
  {
    GL_GET(a, s.auth().find_session("auth_token_hash_rhea", 1700000200000));
    EXPECT_EQ(a->user_id, 1);
    EXPECT_EQ(a->created_at_ms, 1700000100000);
    EXPECT_EQ(a->expires_at_ms, 4100000000000);
    EXPECT_EQ(a->csrf_secret, "csrf_secret_rhea");
    GL_GET(reset, s.auth().check_reset_token("reset_token_hash_pat", 1700000300000));
    EXPECT_EQ(*reset, 2);
  }
  {
    GL_GET(st, s.studies().get_study(1));
    EXPECT_EQ(st->name, "Pick and place");
    EXPECT_EQ(st->description, "Pick up each object and place it in the highlighted section.");
    EXPECT_EQ(st->start_ms, 1700000000000);
    EXPECT_EQ(st->end_ms, 1710000000000);
    EXPECT_EQ(st->session_length_s, 900);
    EXPECT_TRUE(st->repeatable);
    EXPECT_TRUE(st->anonymous_allowed);
    EXPECT_EQ(st->status, StudyStatus::active);
    EXPECT_EQ(st->created_by, 1);
    EXPECT_EQ(st->created_at_ms, 1700000000500);
    // Columns of v6, filled with their defaults on a study written before.
    EXPECT_EQ(st->platform, CrowdPlatform::none);
    EXPECT_EQ(st->completion_redirect, "");
    EXPECT_EQ(st->repeat_rule, RepeatRule::resume);
    EXPECT_EQ(st->consent_text, "");
    EXPECT_FALSE(st->open_token.has_value());
    EXPECT_EQ(s.studies().list_studies()->size(), v >= 6 ? 2u : 1u);
  }
  {
    GL_GET(conds, s.studies().list_conditions(1));
    ASSERT_EQ(conds->size(), 2u);
    EXPECT_EQ((*conds)[0].id, 1);
    EXPECT_EQ((*conds)[0].name, "no feedback");
    EXPECT_EQ((*conds)[0].feedback, FeedbackLevel::none);
    EXPECT_EQ((*conds)[0].interface_layout, "default");
    EXPECT_EQ((*conds)[1].id, 2);
    EXPECT_EQ((*conds)[1].name, "full feedback");
    EXPECT_EQ((*conds)[1].feedback, FeedbackLevel::full);
    EXPECT_EQ((*conds)[1].interface_layout, R"({"panels":["camera","pressure"]})");
    GL_GET(as, s.studies().get_assignment(1, 2));
    EXPECT_EQ(as->condition_id, 2);
    EXPECT_EQ(as->assigned_at_ms, 1700000300000);
    GL_GET(counts, s.studies().assignment_counts(1));
    ASSERT_EQ(counts->size(), 2u);
    using Count = std::pair<std::int64_t, std::int64_t>;
    EXPECT_EQ((*counts)[0], Count(1, 1));
    EXPECT_EQ((*counts)[1], Count(2, 1));
  }
  {
    GL_GET(e, s.environments().get(1));
    EXPECT_EQ(e->name, "bench A");
    EXPECT_EQ(e->object_set, "default");
    EXPECT_EQ(e->seed, 42);
    EXPECT_EQ(e->scene_state_json, R"({"objects":[{"id":"bowl_1","pose":[0.7,0,0.75]}]})");
    EXPECT_EQ(e->scene_version, 3);
    EXPECT_EQ(e->updated_at_ms, 1700000400000);
  }
  {
    GL_GET(slot, s.schedule().get_slot(1));
    EXPECT_EQ(slot->study_id, 1);
    EXPECT_EQ(slot->environment_id, 1);
    EXPECT_EQ(slot->start_ms, 1700003600000);
    EXPECT_EQ(slot->end_ms, 1700005400000);
    EXPECT_EQ(slot->capacity, 2);
    EXPECT_EQ(slot->booked, 1);
    GL_GET(apps, s.schedule().appointments_of_user(2));
    ASSERT_EQ(apps->size(), 1u);
    EXPECT_EQ((*apps)[0].id, 1);
    EXPECT_EQ((*apps)[0].slot_id, 1);
    EXPECT_EQ((*apps)[0].booked_at_ms, 1700000500000);
    GL_GET(links, s.schedule().list_links(1));
    ASSERT_EQ(links->size(), 1u);
    EXPECT_EQ((*links)[0].token_hash, "link_token_hash_1");
    EXPECT_EQ((*links)[0].expires_at_ms, 1800000000000);
    EXPECT_EQ((*links)[0].used_at_ms, 1700000700000);
    EXPECT_EQ((*links)[0].user_id, 3);
    EXPECT_EQ((*links)[0].completion_code, "C0DE7");
    GL_GET(q1, s.schedule().get_queue_entry(1));
    EXPECT_EQ(q1->status, QueueStatus::assigned);
    EXPECT_EQ(q1->environment_id, 1);
    EXPECT_EQ(q1->assigned_at_ms, 1700003600000);
    GL_GET(waiting, s.schedule().waiting_entries(1));
    ASSERT_EQ(waiting->size(), 1u);
    EXPECT_EQ((*waiting)[0].id, 2);
    EXPECT_EQ((*waiting)[0].user_id, 3);
    EXPECT_EQ(s.schedule().queue_position(2).value(), 0);
  }
  {
    GL_GET(ps, s.sessions().get(1));
    EXPECT_EQ(ps->user_id, 2);
    EXPECT_EQ(ps->condition_id, 2);
    EXPECT_EQ(ps->slot_id, 1);
    EXPECT_FALSE(ps->link_id.has_value());
    EXPECT_EQ(ps->started_at_ms, 1700003600000);
    EXPECT_EQ(ps->ended_at_ms, 1700004500000);
    EXPECT_EQ(ps->status, SessionStatus::completed);
    EXPECT_EQ(ps->score, 40);
    EXPECT_EQ(ps->completion_code, "DONE42");
    EXPECT_EQ(ps->measures.successful_pickups, 3);
    EXPECT_EQ(ps->measures.failed_pickups, 1);
    EXPECT_EQ(ps->measures.successful_placements, 2);
    EXPECT_EQ(ps->measures.failed_placements, 1);
    GL_GET(ps2, s.sessions().get(2));
    EXPECT_EQ(ps2->status, SessionStatus::active);
    EXPECT_EQ(ps2->link_id, 1);
    EXPECT_FALSE(ps2->ended_at_ms.has_value());
    EXPECT_EQ(s.sessions().list_by_study(1, 0, 10)->size(), 2u);
  }
  {
    GL_GET(ev, s.events().list_session(1, 0, 10));
    ASSERT_EQ(ev->size(), 3u);
    EXPECT_EQ((*ev)[0].id, 1);
    EXPECT_EQ((*ev)[0].type, "session.start");
    EXPECT_EQ((*ev)[0].payload_json, R"({"condition":"full feedback"})");
    EXPECT_EQ((*ev)[1].id, 2);
    EXPECT_EQ((*ev)[1].type, "grasp.pickup");
    EXPECT_EQ((*ev)[1].time_ms, 1700003700000);
    EXPECT_EQ((*ev)[2].id, 4);
    EXPECT_EQ((*ev)[2].type, "session.end");
    EXPECT_EQ((*ev)[2].payload_json, R"({"score":40})");
  }
}

const std::vector<std::uint8_t> kJpeg = bytes({0xff, 0xd8, 0xff, 0xe0, 1, 2, 3, 4, 0xff, 0xd9});

void expect_demo_cloud(const PointCloud& c) {
  EXPECT_EQ(c.frame, "base_link");
  ASSERT_EQ(c.points.size(), 2u);
  EXPECT_EQ(c.points[0].x, 0.5f);
  EXPECT_EQ(c.points[0].y, 0.25f);
  EXPECT_EQ(c.points[0].z, 1.0f);
  EXPECT_EQ(c.points[0].r, 255);
  EXPECT_EQ(c.points[0].g, 0);
  EXPECT_EQ(c.points[1].x, -0.5f);
  EXPECT_EQ(c.points[1].z, 0.75f);
  EXPECT_EQ(c.points[1].g, 128);
  EXPECT_EQ(c.points[1].b, 255);
}

void check_v2_rows(Store& s) {
  SCOPED_TRACE("rows of version 2");
  GL_GET(d, s.demonstrations().get(1));
  EXPECT_EQ(d->summary.session_id, 1);
  EXPECT_EQ(d->summary.user_id, 2);
  EXPECT_EQ(d->summary.condition_id, 2);
  EXPECT_EQ(d->summary.time_ms, 1700003700000);
  EXPECT_EQ(d->summary.label, "bowl");
  EXPECT_EQ(d->summary.arm, Arm::right);
  expect_pose(d->summary.gripper_pose, 0.625, -0.125, 0.875, 0.5, 0.5, -0.5, 0.5, "base_link");
  EXPECT_EQ(d->summary.point_count, 2);
  EXPECT_EQ(d->summary.image_bytes, 10);
  EXPECT_EQ(d->left_finger.rows, 2);
  EXPECT_EQ(d->left_finger.cols, 2);
  EXPECT_EQ(d->left_finger.values, (std::vector<float>{0.5f, 1.0f, 1.5f, 2.0f}));
  EXPECT_EQ(d->right_finger.rows, 1);
  EXPECT_EQ(d->right_finger.values, (std::vector<float>{0.25f}));
  expect_demo_cloud(d->cloud);
  EXPECT_EQ(d->head_image_jpeg, kJpeg);
  GL_GET(d2, s.demonstrations().get(2));
  EXPECT_FALSE(d2->summary.label.has_value());
  EXPECT_EQ(d2->summary.arm, Arm::left);
  EXPECT_TRUE(d2->head_image_jpeg.empty());
  EXPECT_EQ(d2->left_finger.values, (std::vector<float>{0.25f}));
  GL_GET(gt, s.demonstrations().ground_truth(1));
  EXPECT_EQ(gt->object_id, "bowl_1");
  EXPECT_EQ(gt->object_name, "bowl");
  expect_pose(gt->object_pose, 0.7, 0, 0.75, 1, 0, 0, 0, "base_link");
  EXPECT_EQ(code_of(s.demonstrations().ground_truth(2)), "not_found");
  DemonstrationFilter f;
  f.study_id = 1;
  EXPECT_EQ(s.demonstrations().count(f).value(), 2);
}

void check_v3_rows(Store& s, int v) {
  SCOPED_TRACE("rows of version 3");
  GL_GET(run, s.runs().get(1));
  EXPECT_EQ(run->kind, "build_models");
  EXPECT_EQ(run->parameters_json, R"({"min_points":50})");
  EXPECT_EQ(run->status, RunStatus::succeeded);
  EXPECT_EQ(run->started_at_ms, 1700010001000);
  EXPECT_EQ(run->finished_at_ms, 1700010060000);
  EXPECT_EQ(run->report_text, "# build_models: 2 demonstrations, 1 model");
  EXPECT_EQ(run->report_blob, bytes({0x1f, 0x8b, 0x08, 0x00, 0xde, 0xad, 0xbe, 0xef}));
  GL_GET(run2, s.runs().get(2));
  EXPECT_EQ(run2->status, RunStatus::queued);
  EXPECT_FALSE(run2->started_at_ms.has_value());
  EXPECT_TRUE(run2->report_blob.empty());

  GL_GET(m, s.models().get_model(1));
  EXPECT_EQ(m->summary.label, "bowl");
  EXPECT_EQ(m->summary.parent_run_id, 1);
  EXPECT_EQ(m->summary.metadata_json, R"({"merged":2})");
  EXPECT_EQ(m->summary.point_count, 1);
  EXPECT_EQ(m->summary.updated_at_ms, 1700010070000);
  EXPECT_EQ(m->cloud.frame, "model");
  ASSERT_EQ(m->cloud.points.size(), 1u);
  EXPECT_EQ(m->cloud.points[0].x, 0.125f);
  EXPECT_EQ(m->cloud.points[0].y, -0.25f);
  EXPECT_EQ(m->cloud.points[0].z, 0.5f);
  EXPECT_EQ(m->cloud.points[0].b, 30);
  GL_GET(grasps, s.models().list_grasps(1));
  ASSERT_EQ(grasps->size(), 2u);
  EXPECT_EQ((*grasps)[0].id, 1);
  EXPECT_EQ((*grasps)[0].arm, Arm::right);
  expect_pose((*grasps)[0].pose, 0.0625, 0, 0.125, 0.5, 0.5, -0.5, 0.5, "model");
  EXPECT_EQ((*grasps)[0].attempts, 5);
  EXPECT_EQ((*grasps)[0].successes, 3);
  EXPECT_EQ((*grasps)[0].source_demonstration_id, 1);
  EXPECT_EQ((*grasps)[1].arm, Arm::left);
  EXPECT_EQ((*grasps)[1].attempts, 0);
  EXPECT_FALSE((*grasps)[1].source_demonstration_id.has_value());

  GL_GET(p, s.models().get_merge_pair(1));
  EXPECT_EQ(p->a.kind, CloudKind::demonstration);
  EXPECT_EQ(p->a.id, 1);
  EXPECT_EQ(p->b.kind, CloudKind::model);
  EXPECT_EQ(p->b.id, 1);
  EXPECT_EQ(p->metrics_json, R"({"overlap":0.75})");
  EXPECT_EQ(p->label, MergeLabel::yes);
  EXPECT_EQ(p->source, LabelSource::researcher);
  EXPECT_EQ(p->updated_at_ms, 1700010090000);
  EXPECT_FALSE(p->b_to_a.has_value());  // written before v5: no transform
  EXPECT_EQ(s.models().list_merge_pairs(std::nullopt, 0, 10)->size(), v >= 5 ? 2u : 1u);
}

void check_v5_rows(Store& s) {
  SCOPED_TRACE("rows of version 5");
  GL_GET(p, s.models().get_merge_pair(2));
  EXPECT_EQ(p->b.kind, CloudKind::demonstration);
  EXPECT_EQ(p->b.id, 2);
  EXPECT_EQ(p->label, MergeLabel::unknown);
  EXPECT_EQ(p->source, LabelSource::simulation);
  ASSERT_TRUE(p->b_to_a.has_value());
  expect_pose(*p->b_to_a, 0.01, -0.02, 0.003, 0, 0, 0, 1, "base_link");
}

void check_v6_rows(Store& s) {
  SCOPED_TRACE("rows of version 6");
  GL_GET(st, s.studies().find_study_by_open_token("open_token_abcdef0123456789"));
  EXPECT_EQ(st->id, 2);
  EXPECT_EQ(st->name, "Crowd pilot");
  EXPECT_FALSE(st->start_ms.has_value());
  EXPECT_EQ(st->session_length_s, 600);
  EXPECT_EQ(st->status, StudyStatus::draft);
  EXPECT_EQ(st->platform, CrowdPlatform::prolific);
  EXPECT_EQ(st->completion_redirect, "https://app.prolific.com/submissions/complete?cc={code}");
  EXPECT_EQ(st->repeat_rule, RepeatRule::refuse);
  EXPECT_EQ(st->consent_text, "I agree that my grasps are recorded.");
  GL_GET(c, s.studies().get_condition(3));
  EXPECT_EQ(c->study_id, 2);
  EXPECT_EQ(c->feedback, FeedbackLevel::score);
  GL_GET(p, s.studies().find_platform_participant(2, "PID0123456789"));
  EXPECT_EQ(p->user_id, 3);
  EXPECT_EQ(p->platform, CrowdPlatform::prolific);
  EXPECT_EQ(p->platform_study_id, "STUDY42");
  EXPECT_EQ(p->platform_session_id, "SESSION7");
  EXPECT_EQ(p->attempt, 1);
  EXPECT_EQ(p->consent, ConsentState::accepted);
  EXPECT_EQ(p->consent_at_ms, 1700030100000);
  EXPECT_EQ(p->created_at_ms, 1700030050000);
  GL_GET(p2, s.studies().get_participant(1, 2));
  EXPECT_EQ(p2->platform, CrowdPlatform::none);
  EXPECT_FALSE(p2->platform_pid.has_value());
  EXPECT_EQ(p2->consent, ConsentState::pending);
}

const std::string kMugJson = R"({"name":"mug","visual":"mug.obj","collision":["mug.obj"]})";
const std::string kMugObj = "o mug\nv 0 0 0\nv 0.08 0 0\nv 0 0.08 0.1\nf 1 2 3\n";

void check_v7_rows(Store& s) {
  SCOPED_TRACE("rows of version 7");
  GL_GET(o, s.objects().find_object("mug", std::nullopt));
  EXPECT_EQ(o->id, 1);
  EXPECT_EQ(o->version, 1);
  EXPECT_EQ(o->description_file, "mug.json");
  EXPECT_EQ(o->description_json, kMugJson);
  EXPECT_DOUBLE_EQ(o->extent_m.x, 0.08);
  EXPECT_DOUBLE_EQ(o->extent_m.z, 0.1);
  EXPECT_DOUBLE_EQ(o->mass_kg, 0.3);
  EXPECT_EQ(o->hull_count, 2);
  EXPECT_EQ(o->file_count, 2);
  EXPECT_EQ(o->total_bytes, static_cast<std::int64_t>(kMugJson.size() + kMugObj.size()));
  EXPECT_EQ(o->preview_count, 1);
  EXPECT_EQ(o->created_by, 1);
  GL_GET(files, s.objects().object_files(1));
  ASSERT_EQ(files->size(), 2u);
  EXPECT_EQ((*files)[0].path, "mug.json");
  EXPECT_EQ((*files)[0].bytes, bytes_of(kMugJson));
  EXPECT_EQ((*files)[1].path, "mug.obj");
  EXPECT_EQ((*files)[1].bytes, bytes_of(kMugObj));
  GL_GET(png, s.objects().object_preview(1, 0));
  EXPECT_EQ(*png, bytes({0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0, 1, 2, 3}));
  GL_GET(set, s.objects().find_set("kitchen"));
  EXPECT_EQ(set->created_by, 1);
  ASSERT_EQ(set->members.size(), 2u);
  EXPECT_EQ(set->members[0].builtin, "bowl");
  EXPECT_EQ(set->members[1].object_id, 1);
  EXPECT_EQ(set->members[1].object_name, "mug");
  EXPECT_EQ(set->members[1].object_version, 1);
  // sets of before version 8 stand their objects upright
  EXPECT_FALSE(set->varied_poses);
}

void check_v9_rows(Store& s) {
  SCOPED_TRACE("rows of version 9");
  GL_GET(st, s.studies().get_study(2));
  EXPECT_EQ(nlohmann::json::parse(st->stream_limits_json),
            nlohmann::json({{"max_fps", 15}, {"min_quality", 20}}));
  GL_GET(first, s.studies().get_study(1));
  EXPECT_EQ(first->stream_limits_json, "{}");  // the server's limits
}

void check_v10_rows(Store& s) {
  SCOPED_TRACE("rows of version 10");
  GL_GET(leases, s.leases().list());
  ASSERT_EQ(leases->size(), 1u);
  const EnvironmentLease& l = leases->front();
  EXPECT_EQ(l.environment_id, 1);
  EXPECT_EQ(l.node, "node-a");
  EXPECT_EQ(l.node_url, "http://10.0.0.1:8080");
  EXPECT_EQ(l.instance, "inst-0001");
  EXPECT_EQ(l.epoch, 3);
  EXPECT_EQ(l.acquired_at_ms, 1700060000000);
  EXPECT_EQ(l.expires_at_ms, 1700060015000);
  // still fenced after the upgrade: another instance waits for the expiry
  EXPECT_EQ(s.leases().claim(1, "node-b", "http://b", "inst-b", 1700060014999, 5000).error().code,
            "conflict");
}

void check_v8_rows(Store& s) {
  SCOPED_TRACE("rows of version 8");
  GL_GET(set, s.objects().find_set("lying about"));
  EXPECT_EQ(set->id, 3);
  EXPECT_TRUE(set->varied_poses);
  ASSERT_EQ(set->members.size(), 1u);
  EXPECT_EQ(set->members[0].builtin, "phone");
}

// ---- new rows in every table after the upgrade -------------------------------

// v: the fixture's version. New ids follow the fixture's (SQLite: max + 1;
// PostgreSQL: the identity sequences the dump restored).
void write_new_rows(Store& s, const TestDb& db, int v) {
  SCOPED_TRACE("new rows after the upgrade");
  const std::int64_t t = 1800000000000;
  NewUser nu;
  nu.username = "newcomer";
  nu.email = "new@example.org";
  nu.created_at_ms = t;
  GL_GET(u, s.users().create(nu));
  EXPECT_EQ(u->id, 5);
  nu.username = "Rhea";  // the unique index survived, case-insensitive
  nu.email = std::nullopt;
  EXPECT_EQ(code_of(s.users().create(nu)), "conflict");
  ASSERT_TRUE(s.auth().create_session({"auth_token_hash_new", u->id, t, t + 1000, "csrf"}).ok());
  ASSERT_TRUE(s.auth().create_reset_token({"reset_token_hash_new", u->id, t, t + 1000, {}}).ok());

  NewStudy ns;
  ns.name = "after upgrade";
  ns.status = StudyStatus::active;
  ns.open_token = "open_token_after_upgrade_01";
  ns.created_at_ms = t;
  GL_GET(st, s.studies().create_study(ns));
  EXPECT_EQ(st->id, v >= 6 ? 3 : 2);
  GL_GET(cond, s.studies().create_condition({st->id, "c", FeedbackLevel::score, "default"}));
  EXPECT_EQ(cond->id, v >= 6 ? 4 : 3);
  GL_GET(as, s.studies().assign_condition_balanced(st->id, u->id, t));
  EXPECT_EQ(as->condition_id, cond->id);
  StudyParticipant sp;
  sp.study_id = st->id;
  sp.user_id = u->id;
  sp.platform = CrowdPlatform::mturk;
  sp.platform_pid = "WORKER1";
  sp.created_at_ms = t;
  ASSERT_TRUE(s.studies().add_participant(sp).ok());

  GL_GET(env, s.environments().create({"bench B", "default", 7, t}));
  EXPECT_EQ(env->id, 2);
  EXPECT_EQ(s.environments().save_scene_state(1, R"({"objects":[]})", 3, t).value(), 4);
  GL_GET(slot, s.schedule().create_slot({st->id, env->id, t, t + 3'600'000, 1}));
  EXPECT_EQ(slot->id, 2);
  GL_GET(app, s.schedule().book_slot(1, u->id, t));  // the fixture slot has room for one more
  EXPECT_EQ(app->id, 2);
  GL_GET(link, s.schedule().create_link(st->id, "link_token_hash_new", t, std::nullopt));
  EXPECT_EQ(link->id, 2);
  GL_GET(q, s.schedule().join_queue(st->id, u->id, t));
  EXPECT_EQ(q->id, 3);

  NewParticipantSession ps;
  ps.user_id = u->id;
  ps.study_id = 1;
  ps.condition_id = 1;
  ps.environment_id = 1;
  ps.started_at_ms = t;
  GL_GET(sess, s.sessions().start(ps));
  EXPECT_EQ(sess->id, 3);
  GL_GET(ev, s.events().append({sess->id, t, "session.start", "{}"}));
  EXPECT_EQ(*ev, 5);
  // The event log is still append-only.
  EXPECT_FALSE(db.exec_raw("UPDATE events SET type = 'x' WHERE id = 1"));
  EXPECT_FALSE(db.exec_raw("DELETE FROM events WHERE id = 1"));

  GL_GET(demo, s.demonstrations().add(make_demo(sess->id, 3, 20, 64)));
  EXPECT_EQ(*demo, v >= 2 ? 3 : 1);
  GL_GET(back, s.demonstrations().get(*demo));
  EXPECT_EQ(back->cloud.points.size(), 20u);
  EXPECT_EQ(back->head_image_jpeg.size(), 64u);
  EXPECT_TRUE(s.demonstrations().ground_truth(*demo).ok());

  GL_GET(run, s.runs().create({"build_models", "{}", RunStatus::queued, t}));
  EXPECT_EQ(run->id, v >= 3 ? 3 : 1);
  NewObjectModel nm;
  nm.label = "cup";
  nm.cloud.frame = "model";
  nm.cloud.points.push_back({0.1f, 0.2f, 0.3f, 1, 2, 3});
  nm.parent_run_id = run->id;
  nm.created_at_ms = t;
  GL_GET(model, s.models().create_model(nm));
  EXPECT_EQ(model->summary.id, v >= 3 ? 2 : 1);
  NewModelGrasp ng;
  ng.model_id = model->summary.id;
  ng.pose.frame = "model";
  ng.source_demonstration_id = *demo;
  GL_GET(grasp, s.models().add_grasp(ng));
  EXPECT_EQ(grasp->id, v >= 3 ? 3 : 1);
  NewMergePair mp;
  mp.a = {CloudKind::demonstration, *demo};
  mp.b = {CloudKind::model, model->summary.id};
  mp.b_to_a = Pose{{0.1, 0, 0}, {1, 0, 0, 0}, "base_link"};
  mp.created_at_ms = t;
  GL_GET(pair, s.models().add_merge_pair(mp));
  EXPECT_EQ(pair->id, v >= 5 ? 3 : v >= 3 ? 2 : 1);
  ASSERT_TRUE(pair->b_to_a.has_value());

  NewLibraryObject lo;
  lo.name = "mug";  // the next version of the fixture's mug (v7) or the first
  lo.description_file = "mug.json";
  lo.description_json = kMugJson;
  lo.files = {{"mug.json", bytes_of(kMugJson)}, {"mug.obj", bytes_of(kMugObj)}};
  lo.extent_m = {0.08, 0.08, 0.1};
  lo.mass_kg = 0.3;
  lo.hull_count = 1;
  lo.previews = {bytes({0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a})};
  lo.created_by = u->id;
  lo.created_at_ms = t;
  GL_GET(obj, s.objects().add_object(lo));
  EXPECT_EQ(obj->id, v >= 7 ? 2 : 1);
  EXPECT_EQ(obj->version, v >= 7 ? 2 : 1);
  NewObjectSet os;
  os.name = "after upgrade";
  os.members = {{"bowl", std::nullopt, "", 0}, {std::nullopt, obj->id, "", 0}};
  os.created_at_ms = t;
  os.varied_poses = true;
  GL_GET(set, s.objects().create_set(os));
  // after the fixture's sets (ids 1, and 3 from version 8)
  EXPECT_EQ(set->id, v >= 8 ? 4 : v >= 7 ? 2 : 1);
  EXPECT_EQ(set->members.size(), 2u);
  EXPECT_TRUE(set->varied_poses);
}

// ---- the tests -----------------------------------------------------------------

struct FixtureCase {
  Backend backend;
  int version;
};

void PrintTo(const FixtureCase& c, std::ostream* os) {
  *os << fixture_name(c.backend, c.version);
}

std::string case_name(const ::testing::TestParamInfo<FixtureCase>& info) {
  return std::string(info.param.backend == Backend::sqlite ? "sqlite" : "postgresql") + "_v" +
         std::to_string(info.param.version);
}

std::vector<FixtureCase> all_cases() {
  std::vector<FixtureCase> out;
  for (Backend b : {Backend::sqlite, Backend::postgresql})
    for (int v = 1; v <= kSchemaVersion; ++v) out.push_back({b, v});
  return out;
}

class MigrationFixtureTest : public ::testing::TestWithParam<FixtureCase> {
 protected:
  void SetUp() override { GL_REQUIRE_PG(GetParam().backend); }
};

TEST_P(MigrationFixtureTest, UpgradeKeepsEveryRowAndEndsAtTheFreshSchema) {
  const auto [backend, v] = GetParam();
  std::string dump;
  ASSERT_TRUE(read_text(fixture_path(backend, v), &dump))
      << "missing fixture tests/storage/fixtures/" << fixture_name(backend, v)
      << ": make it with tests/storage/fixtures/make_fixtures.sh BUILD_DIR";

  TestDb db(backend, "fixture.db");
  ASSERT_EQ(db.error(), "");
  ASSERT_EQ(load_fixture(db, dump), "") << "loading " << fixture_name(backend, v);
  // The fixture is what its name says, before any migration of ours ran.
  const Rows before =
      backend == Backend::sqlite
          ? sqlite_rows(db.sqlite_path(), "SELECT max(version) FROM schema_migrations")
          : pg_rows(db.location(), "SELECT max(version) FROM schema_migrations");
  ASSERT_EQ(before, Rows{std::to_string(v)});

  {
    auto s = db.open();  // open_store: migrates to kSchemaVersion
    ASSERT_NE(s, nullptr);
    EXPECT_EQ(s->schema_version().value(), kSchemaVersion);
    EXPECT_EQ(s->integrity_check().value(), "ok");
    check_v1_rows(*s, v);
    if (v >= 2) check_v2_rows(*s);
    if (v >= 3) check_v3_rows(*s, v);
    if (v >= 5) check_v5_rows(*s);
    if (v >= 6) check_v6_rows(*s);
    if (v >= 7) check_v7_rows(*s);
    if (v >= 8) check_v8_rows(*s);
    if (v >= 9) check_v9_rows(*s);
    if (v >= 10) check_v10_rows(*s);
    write_new_rows(*s, db, v);
    EXPECT_EQ(s->integrity_check().value(), "ok");
  }
  // The old migrations are recorded once each, the fixture's with their
  // original times, the new ones after them.
  const std::string versions = "SELECT version FROM schema_migrations ORDER BY version";
  const Rows applied = backend == Backend::sqlite ? sqlite_rows(db.sqlite_path(), versions)
                                                  : pg_rows(db.location(), versions);
  Rows expected;
  for (int i = 1; i <= kSchemaVersion; ++i) expected.push_back(std::to_string(i));
  EXPECT_EQ(applied, expected);

  TestDb fresh(backend, "fresh.db");
  ASSERT_EQ(fresh.error(), "");
  { ASSERT_NE(fresh.open(), nullptr); }
  const Rows fresh_schema = schema_of(fresh);
  ASSERT_GT(fresh_schema.size(), 50u);  // the description is not empty
  const std::string diff = schema_diff(fresh_schema, schema_of(db));
  EXPECT_TRUE(diff.empty()) << "the upgrade from " << fixture_name(backend, v)
                            << " ends at another schema than a fresh database at version "
                            << kSchemaVersion << ":\n"
                            << diff;
}

INSTANTIATE_TEST_SUITE_P(Fixtures, MigrationFixtureTest, ::testing::ValuesIn(all_cases()),
                         case_name);

// A new schema version needs its frozen fixtures: without them the upgrade
// from that version is never tested.
TEST(MigrationFixtureGuardTest, EverySchemaVersionHasCommittedFixtures) {
  for (int v = 1; v <= kSchemaVersion; ++v)
    for (Backend b : {Backend::sqlite, Backend::postgresql}) {
      std::string text;
      EXPECT_TRUE(read_text(fixture_path(b, v), &text) && !text.empty())
          << "kSchemaVersion is " << kSchemaVersion << " but tests/storage/fixtures/"
          << fixture_name(b, v)
          << " is missing: add it with tests/storage/fixtures/make_fixtures.sh BUILD_DIR (it "
             "writes only the missing fixtures of every version up to kSchemaVersion, with the "
             "rows of its data_sql; add a block of rows for the new version there and their "
             "checks in migration_fixtures_test.cpp), and commit it";
    }
  // And no fixture claims a version this build does not know.
  for (Backend b : {Backend::sqlite, Backend::postgresql})
    EXPECT_FALSE(std::filesystem::exists(fixture_path(b, kSchemaVersion + 1)))
        << fixture_name(b, kSchemaVersion + 1) << " exists but kSchemaVersion is "
        << kSchemaVersion;
}

// The fixtures stay small text files (they live in the repository).
TEST(MigrationFixtureGuardTest, FixturesAreSmallText) {
  for (int v = 1; v <= kSchemaVersion; ++v)
    for (Backend b : {Backend::sqlite, Backend::postgresql}) {
      std::string text;
      if (!read_text(fixture_path(b, v), &text)) continue;  // the test above names it
      EXPECT_LT(text.size(), 200u * 1024) << fixture_name(b, v);
      EXPECT_EQ(text.find('\0'), std::string::npos) << fixture_name(b, v);
    }
}

}  // namespace
}  // namespace grasplab::storage
