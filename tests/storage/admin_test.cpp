// grasplab admin's database tasks: status, migrate, and copying a SQLite
// lab into PostgreSQL (every table, blobs byte for byte, ids kept, new ids
// after the copied ones, a non-empty target refused).
#include "grasplab/storage/admin.hpp"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include <sqlite3.h>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::Backend;
using testing::make_demo;
using testing::make_session;
using testing::TestDb;

std::map<std::string, std::int64_t> as_map(const std::vector<TableCount>& v) {
  std::map<std::string, std::int64_t> m;
  for (const auto& c : v) m[c.table] = c.rows;
  return m;
}

class AdminTest : public ::testing::Test {
 protected:
  void SetUp() override { GL_REQUIRE_PG(Backend::postgresql); }
  TestDb sqlite_{Backend::sqlite, "pilot.db"};
  TestDb pg_{Backend::postgresql};
};

// The copy moves every table of the schema: lab_tables() is the list of
// the latest schema's tables (a new migration's table must join it, or
// `admin copy` would leave its rows behind).
TEST(AdminTables, TheCopysTablesAreTheSchemasTables) {
  TestDb db{Backend::sqlite, "tables.db"};
  auto s = db.open();
  ASSERT_NE(s, nullptr);
  s.reset();
  sqlite3* raw = nullptr;
  ASSERT_EQ(
      sqlite3_open_v2(db.dir().file("tables.db").c_str(), &raw, SQLITE_OPEN_READONLY, nullptr),
      SQLITE_OK);
  std::set<std::string> schema;
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(raw,
                               "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT "
                               "LIKE 'sqlite_%' AND name != 'schema_migrations'",
                               -1, &st, nullptr),
            SQLITE_OK);
  while (sqlite3_step(st) == SQLITE_ROW)
    schema.insert(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)));
  sqlite3_finalize(st);
  sqlite3_close(raw);
  const std::set<std::string> copied(lab_tables().begin(), lab_tables().end());
  EXPECT_EQ(copied, schema);
}

TEST_F(AdminTest, StatusReportsVersionAndCountsWithoutMigrating) {
  auto empty = store_status(pg_.location());
  ASSERT_TRUE(empty.ok()) << empty.error().to_string();
  EXPECT_EQ(empty->backend, "postgresql");
  EXPECT_EQ(empty->schema_version, 0);  // status did not migrate
  EXPECT_TRUE(empty->counts.empty());
  auto v = migrate_store(pg_.location());
  ASSERT_TRUE(v.ok()) << v.error().to_string();
  EXPECT_EQ(*v, kSchemaVersion);
  {
    auto s = pg_.open();
    make_session(*s);
  }
  auto st = store_status(pg_.location());
  ASSERT_TRUE(st.ok());
  EXPECT_EQ(st->schema_version, kSchemaVersion);
  EXPECT_EQ(st->counts.size(), lab_tables().size());
  EXPECT_EQ(as_map(st->counts)["users"], 1);
  EXPECT_EQ(as_map(st->counts)["participant_sessions"], 1);
  auto file = store_status(sqlite_.location());
  EXPECT_EQ(file.error().code, "not_found");  // no file yet, and none created
}

TEST_F(AdminTest, CopyMovesAWholeLabWithIdsAndBlobs) {
  std::int64_t demo_id = 0, model_id = 0, run_id = 0, object_id = 0;
  testing::SessionFixture f;
  NewDemonstration demo;
  {
    auto s = sqlite_.open();
    ASSERT_NE(s, nullptr);
    // Gaps in the ids: the copy keeps them as they are.
    for (int i = 0; i < 3; ++i)
      ASSERT_TRUE(s->users().create({.username = "gone_" + std::to_string(i)}).ok());
    f = make_session(*s);
    ASSERT_TRUE(s->auth().create_session({"tok", f.user_id, 0, 1000, "csrf"}).ok());
    ASSERT_TRUE(s->studies().assign_condition_balanced(f.study_id, f.user_id, 5).ok());
    auto slot = s->schedule().create_slot({f.study_id, f.environment_id, 100, 200, 2});
    ASSERT_TRUE(s->schedule().book_slot(slot->id, f.user_id, 7).ok());
    ASSERT_TRUE(s->schedule().create_link(f.study_id, "link-hash", 1, {}).ok());
    ASSERT_TRUE(s->schedule().join_queue(f.study_id, f.user_id, 9).ok());
    for (int i = 0; i < 5; ++i)
      ASSERT_TRUE(s->events().append({f.session_id, i, "tick", "{\"i\":1}"}).ok());
    demo = make_demo(f.session_id, 3, 800, 5000);
    auto d = s->demonstrations().add(demo);
    ASSERT_TRUE(d.ok()) << d.error().to_string();
    demo_id = *d;
    auto run = s->runs().create({.kind = "build_models"});
    ASSERT_TRUE(run.ok());
    run_id = run->id;
    ASSERT_TRUE(s->runs()
                    .finish(run_id, RunStatus::succeeded, 50, "report",
                            std::vector<std::uint8_t>{0, 1, 2, 255, 0})
                    .ok());
    NewObjectModel m;
    m.label = "bowl";
    m.cloud = demo.cloud;
    m.parent_run_id = run_id;
    auto model = s->models().create_model(m);
    ASSERT_TRUE(model.ok());
    model_id = model->summary.id;
    NewModelGrasp g;
    g.model_id = model_id;
    g.source_demonstration_id = demo_id;
    auto grasp = s->models().add_grasp(g);
    ASSERT_TRUE(grasp.ok());
    ASSERT_TRUE(s->models().record_grasp_attempt(grasp->id, true).ok());
    NewMergePair p;
    p.a = {CloudKind::demonstration, demo_id};
    p.b = {CloudKind::model, model_id};
    ASSERT_TRUE(s->models().add_merge_pair(p).ok());
    // The object library: an object with its files and a preview, in a set.
    NewLibraryObject o;
    o.name = "mug";
    o.description_file = "mug.json";
    o.description_json = "{}";
    o.files = {{"mug.json", {'{', '}'}}, {"mesh/tex.png", {0, 255, 7}}};
    o.extent_m = {0.1, 0.1, 0.1};
    o.mass_kg = 0.2;
    o.hull_count = 1;
    o.previews = {{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 1}};
    auto obj = s->objects().add_object(o);
    ASSERT_TRUE(obj.ok()) << obj.error().to_string();
    object_id = obj->id;
    ASSERT_TRUE(s->objects().create_set({"mine", {{std::nullopt, object_id, {}, 0}}}).ok());
  }
  std::vector<std::string> seen;
  auto copied = copy_store(sqlite_.location(), pg_.location(),
                           [&](const std::string& t, std::int64_t) { seen.push_back(t); });
  ASSERT_TRUE(copied.ok()) << copied.error().to_string();
  EXPECT_EQ(seen, lab_tables());
  auto src = store_status(sqlite_.location());
  ASSERT_TRUE(src.ok());
  EXPECT_EQ(as_map(*copied), as_map(src->counts));
  EXPECT_EQ(as_map(*copied)["users"], 4);

  auto s = pg_.open();
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->integrity_check().value(), "ok");
  // The same ids, and the blobs byte for byte.
  auto got = s->demonstrations().get(demo_id);
  ASSERT_TRUE(got.ok()) << got.error().to_string();
  EXPECT_EQ(got->head_image_jpeg, demo.head_image_jpeg);
  ASSERT_EQ(got->cloud.points.size(), demo.cloud.points.size());
  EXPECT_EQ(got->cloud.points[17].x, demo.cloud.points[17].x);
  EXPECT_EQ(got->left_finger.values, demo.left_finger.values);
  EXPECT_TRUE(s->demonstrations().ground_truth(demo_id).ok());
  EXPECT_EQ(s->users().find_by_username("PARTICIPANT_A")->id, f.user_id);
  EXPECT_TRUE(s->auth().find_session("tok", 10).ok());
  EXPECT_EQ(s->runs().get(run_id)->report_blob, (std::vector<std::uint8_t>{0, 1, 2, 255, 0}));
  EXPECT_EQ(s->models().list_grasps(model_id)->at(0).successes, 1);
  EXPECT_EQ(s->events().list_session(f.session_id, 0, 100)->size(), 5u);
  EXPECT_EQ(s->objects().object_files(object_id)->at(0).bytes,
            (std::vector<std::uint8_t>{0, 255, 7}));
  EXPECT_EQ(s->objects().object_preview(object_id, 0)->size(), 9u);
  EXPECT_EQ(s->objects().find_set("mine")->members.at(0).object_name, "mug");
  // The next version and set continue after the copied ids.
  NewLibraryObject again_obj;
  {
    auto files = s->objects().object_files(object_id);
    again_obj.name = "mug";
    again_obj.description_file = "mug.json";
    again_obj.description_json = "{}";
    again_obj.files = *files;
    again_obj.extent_m = {0.1, 0.1, 0.1};
    again_obj.mass_kg = 0.2;
    again_obj.hull_count = 1;
  }
  auto v2 = s->objects().add_object(again_obj);
  ASSERT_TRUE(v2.ok()) << v2.error().to_string();
  EXPECT_EQ(v2->version, 2);
  EXPECT_GT(v2->id, object_id);
  // A one-time link stays one-time after the move.
  EXPECT_TRUE(s->schedule().claim_link("link-hash", std::nullopt, 2).ok());
  // New rows continue after the copied ids.
  auto u = s->users().create({.username = "after_copy"});
  ASSERT_TRUE(u.ok()) << u.error().to_string();
  EXPECT_GT(u->id, f.user_id);
  auto e = s->events().append({f.session_id, 9, "tick", "{}"});
  ASSERT_TRUE(e.ok()) << e.error().to_string();
  EXPECT_EQ(*e, 6);

  // A second copy into the now non-empty target is refused, and changes nothing.
  auto again = copy_store(sqlite_.location(), pg_.location());
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, "conflict");
  EXPECT_EQ(s->users().count().value(), 5);
}

TEST_F(AdminTest, CopyRefusesOtherDirectionsAndOldSources) {
  EXPECT_EQ(copy_store(pg_.location(), sqlite_.location()).error().code, "not_supported");
  EXPECT_EQ(copy_store(sqlite_.location(), pg_.location()).error().code, "not_found");
  ASSERT_TRUE(migrate_to_version(sqlite_.sqlite_path(), 3).ok());
  auto old = copy_store(sqlite_.location(), pg_.location());
  ASSERT_FALSE(old.ok());
  EXPECT_EQ(old.error().code, "conflict");
  EXPECT_NE(old.error().message.find("admin migrate"), std::string::npos);
}

}  // namespace
}  // namespace grasplab::storage
