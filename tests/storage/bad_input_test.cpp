// Bad input and faults: every rejection is an Error naming the field, and
// nothing changes after a rejected write. On both backends (/sqlite,
// /postgresql); the lock and size-cap faults are SQLite's (the PostgreSQL
// lock timeout is in db_writer_test).
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <cmath>
#include <limits>
#include <thread>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::make_demo;
using testing::make_session;
using testing::open_or_die;
using testing::TempDir;

using testing::Backend;
using testing::TestDb;

class BadInputTest : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override {
    GL_REQUIRE_PG(GetParam());
    store_ = db_.open();
    ASSERT_NE(store_, nullptr);
    f_ = make_session(*store_);
  }
  std::int64_t demo_count() { return store_->demonstrations().count({}).value(); }
  TestDb db_{GetParam(), "bad.db"};
  std::unique_ptr<Store> store_;
  testing::SessionFixture f_;
};

TEST_P(BadInputTest, SqlMetacharactersAreStoredVerbatim) {
  const std::string evil = "Robert'); DROP TABLE users;-- \" % _ \\ ;";
  auto u = store_->users().create({std::nullopt, evil, Role::participant, {}, false, 0});
  ASSERT_TRUE(u.ok()) << u.error().to_string();
  EXPECT_EQ(store_->users().get(u->id)->username, evil);
  EXPECT_EQ(store_->users().find_by_username(evil)->id, u->id);
  // A LIKE wildcard does not match other rows.
  EXPECT_EQ(store_->users().find_by_username("%").error().code, "not_found");
  EXPECT_EQ(store_->users().count().value(), 2);
  auto st = store_->studies().create_study(
      {.name = "x' OR '1'='1", .description = "'; DELETE FROM studies; --"});
  ASSERT_TRUE(st.ok());
  EXPECT_EQ(store_->studies().get_study(st->id)->description, "'; DELETE FROM studies; --");
  EXPECT_EQ(store_->studies().list_studies()->size(), 2u);
}

TEST_P(BadInputTest, OverlongStringsAreRejectedWithTheirField) {
  auto u = store_->users().create(
      {std::nullopt, std::string(kMaxUsername + 1, 'a'), Role::participant, {}, false, 0});
  ASSERT_FALSE(u.ok());
  EXPECT_EQ(u.error().code, "invalid_argument");
  EXPECT_EQ(u.error().field, "username");
  auto e = store_->users().create(
      {std::string(300, 'e') + "@x.org", "fine_name", Role::participant, {}, false, 0});
  EXPECT_EQ(e.error().field, "email");
  auto s = store_->studies().create_study({.name = std::string(kMaxName + 1, 's')});
  EXPECT_EQ(s.error().field, "name");
  auto c = store_->studies().create_condition(
      {f_.study_id, "ok", FeedbackLevel::none, std::string(kMaxLayout + 1, 'l')});
  EXPECT_EQ(c.error().field, "interface_layout");
  EXPECT_EQ(store_->demonstrations().set_label(1, std::string(kMaxLabel + 1, 'x')).error().field,
            "label");
  auto ev = store_->events().append(
      {f_.session_id, 0, "big", "\"" + std::string(kMaxEventPayload, 'x') + "\""});
  EXPECT_EQ(ev.error().field, "payload_json");
  // Invalid UTF-8 and NUL bytes are rejected too.
  EXPECT_EQ(store_->users().create({.username = std::string("ab\xff", 3)}).error().field,
            "username");
  EXPECT_EQ(store_->users().create({.username = std::string("ab\0c", 4)}).error().field,
            "username");
  EXPECT_EQ(store_->users().count().value(), 1);
  EXPECT_EQ(store_->studies().list_studies()->size(), 1u);
}

TEST_P(BadInputTest, WrongEnumTokensAreRejected) {
  auto r = parse_role("superuser");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "invalid_argument");
  EXPECT_EQ(r.error().field, "role");
  EXPECT_NE(r.error().message.find("participant, researcher, admin"), std::string::npos);
  EXPECT_EQ(parse_feedback_level("FULL").error().field, "feedback_level");
  EXPECT_EQ(parse_merge_label("maybe").error().code, "invalid_argument");
  EXPECT_EQ(parse_feedback_level("score").value(), FeedbackLevel::score);
  EXPECT_EQ(parse_run_status(to_string(RunStatus::cancelled)).value(), RunStatus::cancelled);
  // Out-of-range enum values can't reach the database either: the CHECK
  // constraints reject them even from raw SQL.
  EXPECT_FALSE(db_.exec_raw("UPDATE users SET role='root'"));
  EXPECT_EQ(store_->users().get(f_.user_id)->role, Role::participant);
  // Event types and run kinds are tokens.
  EXPECT_EQ(store_->events().append({f_.session_id, 0, "Pickup Done", "{}"}).error().field, "type");
  EXPECT_EQ(store_->runs().create({.kind = "DROP TABLE"}).error().field, "kind");
}

TEST_P(BadInputTest, NanPosesAndBadCloudsAreRejectedAndNothingIsWritten) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  NewDemonstration d = make_demo(f_.session_id, 1);
  d.gripper_pose.position.x = nan;
  auto r = store_->demonstrations().add(d);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "invalid_argument");
  EXPECT_EQ(r.error().field, "gripper_pose.position");

  d = make_demo(f_.session_id, 1);
  d.gripper_pose.orientation = {2, 0, 0, 0};
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "gripper_pose.orientation");

  d = make_demo(f_.session_id, 1);
  d.ground_truth->object_pose.orientation.x = std::numeric_limits<double>::infinity();
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "ground_truth.object_pose.orientation");

  d = make_demo(f_.session_id, 1);
  d.cloud.points[10].y = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "cloud");

  d = make_demo(f_.session_id, 1);
  d.cloud.points.clear();
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "cloud");

  d = make_demo(f_.session_id, 1);
  d.cloud.points.resize(kMaxCloudPoints + 1);
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "cloud");

  d = make_demo(f_.session_id, 1);
  d.head_image_jpeg.assign(kMaxImageBytes + 1, 0xff);
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "head_image_jpeg");

  d = make_demo(f_.session_id, 1);
  d.head_image_jpeg = {'G', 'I', 'F', '8'};
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "head_image_jpeg");

  d = make_demo(f_.session_id, 1);
  d.left_finger.values.pop_back();
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "left_finger.values");

  d = make_demo(f_.session_id, 1);
  d.right_finger.rows = 65;
  EXPECT_EQ(store_->demonstrations().add(d).error().field, "right_finger");

  d = make_demo(f_.session_id, 1);
  d.session_id = 999;
  EXPECT_EQ(store_->demonstrations().add(d).error().code, "not_found");

  EXPECT_EQ(demo_count(), 0);
  EXPECT_TRUE(store_->demonstrations().add(make_demo(f_.session_id, 1)).ok());
  EXPECT_EQ(demo_count(), 1);
}

TEST_P(BadInputTest, RangesOfNumbersAreChecked) {
  NewStudy s{.name = "s"};
  s.session_length_s = 10;
  EXPECT_EQ(store_->studies().create_study(s).error().field, "session_length_s");
  s.session_length_s = 1200;
  s.start_ms = 100;
  s.end_ms = 50;
  EXPECT_EQ(store_->studies().create_study(s).error().field, "end_ms");
  EXPECT_EQ(store_->schedule().create_slot({f_.study_id, {}, 100, 100, 1}).error().field, "end_ms");
  EXPECT_EQ(store_->schedule().create_slot({f_.study_id, {}, 0, 100, 0}).error().field, "capacity");
  EXPECT_EQ(store_->users().list(0, 0).error().field, "limit");
  EXPECT_EQ(store_->users().list(0, kMaxListLimit + 1).error().field, "limit");
  EXPECT_EQ(store_->sessions().update_progress(f_.session_id, 0, {-1, 0, 0, 0}).error().field,
            "measures.successful_pickups");
}

TEST_P(BadInputTest, DecodersRejectCorruptBlobs) {
  std::vector<std::uint8_t> blob = encode_pressure_blob({2, 2, {1, 2, 3, 4}});
  EXPECT_TRUE(decode_pressure_blob(blob).ok());
  auto truncated = blob;
  truncated.pop_back();
  EXPECT_EQ(decode_pressure_blob(truncated).error().code, "corrupt");
  auto bad_magic = blob;
  bad_magic[0] = 'X';
  EXPECT_EQ(decode_pressure_blob(bad_magic).error().code, "corrupt");
  auto nan_cell = blob;
  nan_cell[12] = nan_cell[13] = 0xff;
  nan_cell[14] = nan_cell[15] = 0xff;
  EXPECT_EQ(decode_pressure_blob(nan_cell).error().code, "corrupt");
  EXPECT_EQ(decode_pressure_blob({}).error().code, "corrupt");
}

TEST_P(BadInputTest, LockedDatabaseAnswersBusyAfterTheTimeout) {
  if (GetParam() != Backend::sqlite) GTEST_SKIP() << "a SQLite file fault";
  auto quick = open_sqlite_store(db_.sqlite_path(), {.busy_timeout_ms = 200});
  ASSERT_TRUE(quick.ok());
  // Another connection holds the write lock.
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(db_.sqlite_path().c_str(), &raw), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(raw, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr), SQLITE_OK);
  const auto t0 = std::chrono::steady_clock::now();
  auto r = (*quick)->events().append({f_.session_id, 1, "tick", "{}"});
  const auto waited = std::chrono::steady_clock::now() - t0;
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "busy");
  EXPECT_GE(waited, std::chrono::milliseconds(150));
  // Readers are not blocked by the writer (WAL).
  EXPECT_TRUE((*quick)->users().get(f_.user_id).ok());
  sqlite3_exec(raw, "ROLLBACK", nullptr, nullptr, nullptr);
  sqlite3_close(raw);
  EXPECT_TRUE((*quick)->events().append({f_.session_id, 1, "tick", "{}"}).ok());
}

TEST_P(BadInputTest, FullDatabaseAnswersIoErrorAndKeepsEarlierData) {
  if (GetParam() != Backend::sqlite) GTEST_SKIP() << "a SQLite file fault";
  // A size cap behaves like a full disk.
  store_.reset();
  auto capped = open_sqlite_store(db_.sqlite_path(), {.max_page_count = 60});
  ASSERT_TRUE(capped.ok()) << capped.error().to_string();
  auto& s = **capped;
  auto first = s.demonstrations().add(make_demo(f_.session_id, 1, 100, 100));
  ASSERT_TRUE(first.ok()) << first.error().to_string();
  auto big = s.demonstrations().add(make_demo(f_.session_id, 2, 20'000, 300'000));
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.error().code, "io_error");
  EXPECT_EQ(s.demonstrations().count({}).value(), 1);
  EXPECT_TRUE(s.demonstrations().get(*first).ok());
  EXPECT_EQ(s.integrity_check().value(), "ok");
}

INSTANTIATE_TEST_SUITE_P(, BadInputTest, ::testing::Values(Backend::sqlite, Backend::postgresql),
                         testing::backend_name);

}  // namespace
}  // namespace grasplab::storage
