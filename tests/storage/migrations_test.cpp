// Migrations: from an empty file, from every earlier schema version (with
// data written at that version), refusal of newer files, concurrent openers.
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <thread>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::make_demo;
using testing::make_session;
using testing::open_or_die;
using testing::TempDir;

// Runs SQL directly on the file (as an older grasplab would have).
void raw_exec(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  EXPECT_EQ(rc, SQLITE_OK) << (err ? err : "") << " in " << sql;
  sqlite3_free(err);
  sqlite3_close(db);
}

std::int64_t raw_count(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  sqlite3_stmt* s = nullptr;
  std::int64_t n = -1;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s, nullptr) == SQLITE_OK &&
      sqlite3_step(s) == SQLITE_ROW)
    n = sqlite3_column_int64(s, 0);
  sqlite3_finalize(s);
  sqlite3_close(db);
  return n;
}

TEST(MigrationsTest, EmptyFileGetsEveryMigrationOnce) {
  TempDir dir;
  const std::string path = dir.file("m.db");
  EXPECT_EQ(read_schema_version(path).value(), 0);
  EXPECT_FALSE(std::filesystem::exists(path));  // asking does not create the file
  {
    auto s = open_or_die(path);
    ASSERT_NE(s, nullptr);
    EXPECT_EQ(s->schema_version().value(), kSchemaVersion);
  }
  {
    auto s = open_or_die(path);  // second open applies nothing
    ASSERT_NE(s, nullptr);
  }
  EXPECT_EQ(raw_count(path, "SELECT count(*) FROM schema_migrations"), kSchemaVersion);
  EXPECT_EQ(raw_count(path, "SELECT max(version) FROM schema_migrations"), kSchemaVersion);
}

// The v1 fixture: a v1 schema with rows in it, written with raw SQL.
void build_v1_with_data(const std::string& path) {
  ASSERT_TRUE(migrate_to_version(path, 1).ok());
  ASSERT_EQ(read_schema_version(path).value(), 1);
  EXPECT_EQ(raw_count(path, "SELECT count(*) FROM sqlite_master WHERE name='demonstrations'"), 0);
  raw_exec(
      path,
      "INSERT INTO users(id, username, role, created_at_ms) VALUES(1, 'old', 'participant', 1);"
      "INSERT INTO studies(id, name, status, created_at_ms) VALUES(1, 'old study', 'active', 1);"
      "INSERT INTO conditions(id, study_id, name, feedback_level, interface_layout) "
      "VALUES(1, 1, 'full', 'full', 'default');"
      "INSERT INTO environments(id, name, object_set, seed, created_at_ms, updated_at_ms) "
      "VALUES(1, 'env', 'default', 3, 1, 1);"
      "INSERT INTO participant_sessions(id, user_id, study_id, condition_id, environment_id, "
      "started_at_ms, status) VALUES(1, 1, 1, 1, 1, 5, 'active');"
      "INSERT INTO events(session_id, time_ms, type, payload_json) VALUES(1, 6, 'start', '{}');");
}

TEST(MigrationsTest, UpgradesV1FileKeepingItsData) {
  TempDir dir;
  const std::string path = dir.file("v1.db");
  build_v1_with_data(path);
  auto s = open_or_die(path);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->schema_version().value(), kSchemaVersion);
  EXPECT_EQ(s->users().get(1)->username, "old");
  EXPECT_EQ(s->events().list_session(1, 0, 10)->size(), 1u);
  // The tables of v2 and v3 work on the upgraded file.
  auto demo = s->demonstrations().add(make_demo(1, 5));
  ASSERT_TRUE(demo.ok()) << demo.error().to_string();
  EXPECT_EQ(s->demonstrations().get(*demo)->summary.study_id, 1);
  EXPECT_TRUE(s->runs().create({"build_models", "{}", RunStatus::queued, 0}).ok());
  EXPECT_EQ(s->integrity_check().value(), "ok");
}

TEST(MigrationsTest, UpgradesFromEveryEarlierVersion) {
  for (int v = 0; v < kSchemaVersion; ++v) {
    SCOPED_TRACE("from version " + std::to_string(v));
    TempDir dir;
    const std::string path = dir.file("v.db");
    ASSERT_TRUE(migrate_to_version(path, v).ok());
    EXPECT_EQ(read_schema_version(path).value(), v);
    if (v >= 1) {
      auto s = open_sqlite_store(path, {.migrate = false});
      ASSERT_FALSE(s.ok());  // an old file is not used without migrating
      EXPECT_EQ(s.error().code, "conflict");
    }
    auto s = open_or_die(path);
    ASSERT_NE(s, nullptr);
    EXPECT_EQ(s->schema_version().value(), kSchemaVersion);
    auto f = make_session(*s);
    EXPECT_TRUE(s->demonstrations().add(make_demo(f.session_id, 1)).ok());
    EXPECT_EQ(raw_count(path, "SELECT count(*) FROM schema_migrations"), kSchemaVersion);
  }
}

// A merge pair written by a v4 grasplab (no transform columns) stays readable
// after the v5 upgrade, without a transform; new pairs keep theirs.
TEST(MigrationsTest, V4MergePairIsReadWithoutTransformAfterUpgrade) {
  TempDir dir;
  const std::string path = dir.file("v4.db");
  ASSERT_TRUE(migrate_to_version(path, 4).ok());
  raw_exec(path,
           "INSERT INTO merge_pairs(id, a_kind, a_demonstration_id, a_model_id, b_kind, "
           "b_demonstration_id, b_model_id, metrics_json, label, source, created_at_ms, "
           "updated_at_ms) VALUES(7, 'demonstration', NULL, NULL, 'demonstration', NULL, NULL, "
           "'{\"overlap\":0.5}', 'unknown', 'researcher', 3, 3)");
  auto s = open_or_die(path);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->schema_version().value(), kSchemaVersion);
  auto old = s->models().get_merge_pair(7);
  ASSERT_TRUE(old.ok()) << old.error().to_string();
  EXPECT_EQ(old->metrics_json, R"({"overlap":0.5})");
  EXPECT_FALSE(old->b_to_a.has_value());
  auto f = make_session(*s);
  auto demo = s->demonstrations().add(make_demo(f.session_id, 1));
  ASSERT_TRUE(demo.ok());
  NewMergePair p;
  p.a = {CloudKind::demonstration, *demo};
  p.b = {CloudKind::demonstration, *demo};
  p.b_to_a =
      Pose{{0.01, -0.02, 0.003}, {0.7071067811865476, 0, 0, 0.7071067811865476}, "base_link"};
  auto added = s->models().add_merge_pair(p);
  ASSERT_TRUE(added.ok()) << added.error().to_string();
  ASSERT_TRUE(added->b_to_a.has_value());
  EXPECT_DOUBLE_EQ(added->b_to_a->position.y, -0.02);
  auto listed = s->models().list_merge_pairs(std::nullopt, 0, 10);
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 2u);
  EXPECT_FALSE((*listed)[0].b_to_a.has_value());
  EXPECT_TRUE((*listed)[1].b_to_a.has_value());
  EXPECT_EQ(s->integrity_check().value(), "ok");
}

TEST(MigrationsTest, FileFromNewerGrasplabIsRefused) {
  TempDir dir;
  const std::string path = dir.file("new.db");
  { ASSERT_NE(open_or_die(path), nullptr); }
  raw_exec(path, "INSERT INTO schema_migrations VALUES(99, 'future', 0)");
  auto s = open_sqlite_store(path);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, "conflict");
}

TEST(MigrationsTest, ConcurrentFirstOpensMigrateOnce) {
  TempDir dir;
  const std::string path = dir.file("race.db");
  std::vector<std::thread> threads;
  std::atomic<int> ok{0};
  for (int i = 0; i < 8; ++i)
    threads.emplace_back([&] {
      auto s = open_sqlite_store(path, {.busy_timeout_ms = 20'000});
      if (s.ok()) ++ok;
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(ok.load(), 8);
  EXPECT_EQ(raw_count(path, "SELECT count(*) FROM schema_migrations"), kSchemaVersion);
}

}  // namespace
}  // namespace grasplab::storage
