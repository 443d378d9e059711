// Round trips through every repository, on both backends: a real SQLite
// file and a real PostgreSQL database (parameterised: /sqlite, /postgresql).
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <fstream>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::make_demo;
using testing::make_session;
using testing::open_or_die;
using testing::TempDir;

using testing::Backend;
using testing::TestDb;

class RepositoriesTest : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override {
    GL_REQUIRE_PG(GetParam());
    store_ = db_.open();
    ASSERT_NE(store_, nullptr);
  }
  bool sqlite() const { return GetParam() == Backend::sqlite; }
  TestDb db_{GetParam()};
  std::unique_ptr<Store> store_;
};

// Environment leases of lab nodes: taken when free or expired, kept by
// their instance, taken over (epoch + 1) only after expiry, renewed only by
// the holder of that epoch, released on a clean stop.
TEST_P(RepositoriesTest, EnvironmentLeasesAreHeldUntilTheyExpireAndFencedByEpoch) {
  auto env = store_->environments().create({"bench", "default", 3, 1000});
  ASSERT_TRUE(env.ok()) << env.error().to_string();
  LeaseRepository& leases = store_->leases();
  const std::int64_t id = env->id;
  auto a = leases.claim(id, "node-a", "http://10.0.0.1:8080", "inst-a", 10'000, 5'000);
  ASSERT_TRUE(a.ok()) << a.error().to_string();
  EXPECT_EQ(a->epoch, 1);
  EXPECT_EQ(a->node, "node-a");
  EXPECT_EQ(a->expires_at_ms, 15'000);
  // another node while it is held: conflict, naming the holder
  auto b = leases.claim(id, "node-b", "http://10.0.0.2:8080", "inst-b", 14'999, 5'000);
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.error().code, "conflict");
  EXPECT_EQ(b.error().field, "environment_id");
  EXPECT_NE(b.error().message.find("node-a"), std::string::npos) << b.error().message;
  // the holder renews (same epoch) and claims again without a new epoch
  EXPECT_TRUE(leases.renew(id, "inst-a", 1, 14'000, 5'000).value());
  auto again = leases.claim(id, "node-a", "http://10.0.0.1:8080", "inst-a", 14'500, 5'000);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->epoch, 1);
  EXPECT_EQ(again->acquired_at_ms, 10'000);
  // a restarted node-a is a new instance: it waits for the expiry like anyone
  EXPECT_EQ(leases.claim(id, "node-a", "http://10.0.0.1:8080", "inst-a2", 19'000, 5'000)
                .error()
                .code,
            "conflict");
  // expired (19'500): node b takes it over with a new epoch
  b = leases.claim(id, "node-b", "http://10.0.0.2:8080", "inst-b", 19'500, 5'000);
  ASSERT_TRUE(b.ok()) << b.error().to_string();
  EXPECT_EQ(b->epoch, 2);
  EXPECT_EQ(b->acquired_at_ms, 19'500);
  // the old holder can no longer renew: it must stop its worker
  EXPECT_FALSE(leases.renew(id, "inst-a", 1, 19'600, 5'000).value());
  EXPECT_FALSE(leases.renew(id, "inst-b", 1, 19'600, 5'000).value());  // wrong epoch
  EXPECT_TRUE(leases.renew(id, "inst-b", 2, 19'600, 5'000).value());
  // releasing someone else's lease does nothing; the holder's frees it
  ASSERT_TRUE(leases.release(id, "inst-a").ok());
  ASSERT_EQ(leases.list()->size(), 1u);
  EXPECT_EQ(leases.list()->front().node, "node-b");
  ASSERT_TRUE(leases.release(id, "inst-b").ok());
  EXPECT_TRUE(leases.list()->empty());
  auto c = leases.claim(id, "node-c", "http://10.0.0.3:8080", "inst-c", 19'700, 5'000);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->epoch, 1);  // a released lease starts over
  // bad input is named
  EXPECT_EQ(leases.claim(999'999, "node-a", "u", "i", 1, 5'000).error().code, "not_found");
  EXPECT_EQ(leases.claim(id, "Node A", "u", "i", 1, 5'000).error().field, "node");
  EXPECT_EQ(leases.claim(id, "-a", "u", "i", 1, 5'000).error().field, "node");
  EXPECT_EQ(leases.claim(id, "a", "", "i", 1, 5'000).error().field, "node_url");
  EXPECT_EQ(leases.claim(id, "a", "u", "", 1, 5'000).error().field, "instance");
  EXPECT_EQ(leases.claim(id, "a", "u", "i", 1, 10).error().field, "ttl_ms");
  EXPECT_EQ(leases.renew(id, "i", 1, 1, 10'000'000).error().field, "ttl_ms");
}

TEST_P(RepositoriesTest, OpenSetsWalForeignKeysAndLatestSchema) {
  EXPECT_EQ(store_->backend(), sqlite() ? "sqlite" : "postgresql");
  EXPECT_EQ(store_->schema_version().value(), kSchemaVersion);
  EXPECT_EQ(store_->integrity_check().value(), "ok");
  if (sqlite()) {
    // The WAL file exists next to the database once something was written.
    EXPECT_TRUE(std::filesystem::exists(db_.dir().file("lab.db-wal")));
  } else {
    // One migration row per version, applied once.
    EXPECT_TRUE(db_.exec_raw("DO $$ BEGIN IF (SELECT count(*) FROM schema_migrations) <> " +
                             std::to_string(kSchemaVersion) +
                             " THEN RAISE EXCEPTION 'wrong count'; END IF; END $$"));
  }
  // Foreign keys hold even for raw SQL on PostgreSQL (SQLite enforces them
  // per connection: the Store's connections turn them on).
  if (!sqlite()) {
    EXPECT_FALSE(db_.exec_raw("INSERT INTO auth_sessions VALUES('x', 9999, 0, 1, 's')"));
  }
}

TEST_P(RepositoriesTest, UsersRoundTripAndUniqueness) {
  NewUser u;
  u.username = "Alice";
  u.email = "alice@example.org";
  u.role = Role::researcher;
  u.password_hash = "$argon2id$v=19$m=65536,t=2,p=1$c2FsdA$aGFzaA";
  u.created_at_ms = 123;
  auto a = store_->users().create(u);
  ASSERT_TRUE(a.ok()) << a.error().to_string();
  EXPECT_GT(a->id, 0);
  EXPECT_EQ(a->role, Role::researcher);
  EXPECT_EQ(*a->password_hash, *u.password_hash);

  auto by_name = store_->users().find_by_username("alice");  // case-insensitive
  ASSERT_TRUE(by_name.ok());
  EXPECT_EQ(by_name->id, a->id);
  auto by_email = store_->users().find_by_email("ALICE@example.org");
  ASSERT_TRUE(by_email.ok());
  EXPECT_EQ(by_email->username, "Alice");

  auto dup = store_->users().create(u);
  ASSERT_FALSE(dup.ok());
  EXPECT_EQ(dup.error().code, "conflict");

  ASSERT_TRUE(store_->users().set_role(a->id, Role::admin).ok());
  ASSERT_TRUE(store_->users().set_password_hash(a->id, "$argon2id$new").ok());
  ASSERT_TRUE(store_->users().set_disabled(a->id, true).ok());
  auto again = store_->users().get(a->id);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->role, Role::admin);
  EXPECT_EQ(*again->password_hash, "$argon2id$new");
  EXPECT_TRUE(again->disabled);
  EXPECT_EQ(store_->users().get(9999).error().code, "not_found");
  EXPECT_EQ(store_->users().set_role(9999, Role::admin).error().code, "not_found");

  NewUser anon;
  anon.username = "anon-1";
  anon.anonymous = true;
  ASSERT_TRUE(store_->users().create(anon).ok());
  EXPECT_EQ(store_->users().count().value(), 2);
  auto list = store_->users().list(0, 10);
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 2u);
  EXPECT_FALSE((*list)[1].email.has_value());
  EXPECT_TRUE((*list)[1].anonymous);
}

TEST_P(RepositoriesTest, AuthSessionsExpireAndResetTokensAreSingleUse) {
  auto u = store_->users().create({std::nullopt, "bob", Role::participant, "h", false, 0});
  ASSERT_TRUE(u.ok());
  AuthSession a{"tokenhash1", u->id, 1000, 5000, "csrf-secret"};
  ASSERT_TRUE(store_->auth().create_session(a).ok());
  auto found = store_->auth().find_session("tokenhash1", 4999);
  ASSERT_TRUE(found.ok());
  EXPECT_EQ(found->user_id, u->id);
  EXPECT_EQ(found->csrf_secret, "csrf-secret");
  EXPECT_EQ(store_->auth().find_session("tokenhash1", 5000).error().code, "not_found");
  ASSERT_TRUE(store_->auth().extend_session("tokenhash1", 9000).ok());
  EXPECT_TRUE(store_->auth().find_session("tokenhash1", 8000).ok());
  EXPECT_EQ(store_->auth().create_session(a).error().code, "conflict");
  ASSERT_TRUE(store_->auth().delete_session("tokenhash1").ok());
  EXPECT_EQ(store_->auth().find_session("tokenhash1", 1000).error().code, "not_found");

  ASSERT_TRUE(store_->auth().create_reset_token({"reset1", u->id, 1000, 2000, std::nullopt}).ok());
  // checking a token does not use it
  auto checked = store_->auth().check_reset_token("reset1", 1400);
  ASSERT_TRUE(checked.ok()) << checked.error().to_string();
  EXPECT_EQ(*checked, u->id);
  EXPECT_EQ(store_->auth().check_reset_token("reset1", 2000).error().code, "not_found");
  EXPECT_EQ(store_->auth().check_reset_token("nope", 0).error().code, "not_found");
  auto used = store_->auth().consume_reset_token("reset1", 1500);
  ASSERT_TRUE(used.ok()) << used.error().to_string();
  EXPECT_EQ(*used, u->id);
  EXPECT_EQ(store_->auth().consume_reset_token("reset1", 1600).error().code, "conflict");
  EXPECT_EQ(store_->auth().check_reset_token("reset1", 1600).error().code, "conflict");
  ASSERT_TRUE(store_->auth().create_reset_token({"reset2", u->id, 1000, 2000, std::nullopt}).ok());
  EXPECT_EQ(store_->auth().consume_reset_token("reset2", 2000).error().code, "not_found");
  EXPECT_EQ(store_->auth().consume_reset_token("nope", 0).error().code, "not_found");

  ASSERT_TRUE(store_->auth().create_session({"t2", u->id, 0, 10, "s"}).ok());
  ASSERT_TRUE(store_->auth().create_session({"t3", u->id, 0, 100, "s"}).ok());
  EXPECT_EQ(store_->auth().purge_expired(50).value(), 1);  // t2
  EXPECT_EQ(store_->auth().find_session("t3", 50)->user_id, u->id);
  EXPECT_EQ(store_->auth().delete_sessions_of_user(u->id).value(), 1);  // t3
  EXPECT_EQ(store_->auth().purge_expired(3000).value(), 2);             // reset1, reset2
}

TEST_P(RepositoriesTest, StudiesConditionsAndUpdates) {
  NewStudy ns;
  ns.name = "Grasp study";
  ns.description = "Pick up objects";
  ns.start_ms = 100;
  ns.end_ms = 200;
  ns.repeatable = true;
  ns.anonymous_allowed = true;
  auto st = store_->studies().create_study(ns);
  ASSERT_TRUE(st.ok()) << st.error().to_string();
  EXPECT_EQ(st->session_length_s, 1200);  // the paper's 20 minutes by default
  EXPECT_TRUE(st->repeatable);
  Study changed = *st;
  changed.status = StudyStatus::active;
  changed.session_length_s = 600;
  ASSERT_TRUE(store_->studies().update_study(changed).ok());
  auto got = store_->studies().get_study(st->id);
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->status, StudyStatus::active);
  EXPECT_EQ(got->session_length_s, 600);
  EXPECT_EQ(*got->end_ms, 200);

  for (auto [name, level] :
       {std::pair{"none", FeedbackLevel::none}, std::pair{"score", FeedbackLevel::score},
        std::pair{"full", FeedbackLevel::full}}) {
    auto c = store_->studies().create_condition({st->id, name, level, "default"});
    ASSERT_TRUE(c.ok()) << c.error().to_string();
    EXPECT_EQ(c->feedback, level);
  }
  auto dup = store_->studies().create_condition({st->id, "full", FeedbackLevel::full, "x"});
  EXPECT_EQ(dup.error().code, "conflict");
  EXPECT_EQ(dup.error().field, "name");
  auto orphan = store_->studies().create_condition({999, "c", FeedbackLevel::none, "x"});
  EXPECT_EQ(orphan.error().code, "not_found");
  auto conds = store_->studies().list_conditions(st->id);
  ASSERT_TRUE(conds.ok());
  ASSERT_EQ(conds->size(), 3u);
  EXPECT_EQ((*conds)[1].feedback, FeedbackLevel::score);
  EXPECT_EQ(store_->studies().list_studies()->size(), 1u);
}

TEST_P(RepositoriesTest, EnvironmentSceneStateUsesOptimisticVersions) {
  auto e = store_->environments().create({"lab-1", "default", 7, 10});
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->scene_version, 0);
  EXPECT_FALSE(e->scene_state_json);
  auto v1 = store_->environments().save_scene_state(e->id, R"({"objects":[1,2]})", 0, 20);
  ASSERT_TRUE(v1.ok()) << v1.error().to_string();
  EXPECT_EQ(*v1, 1);
  auto stale = store_->environments().save_scene_state(e->id, R"({"objects":[]})", 0, 30);
  EXPECT_EQ(stale.error().code, "conflict");
  auto got = store_->environments().get(e->id);
  EXPECT_EQ(*got->scene_state_json, R"({"objects":[1,2]})");
  EXPECT_EQ(got->scene_version, 1);
  EXPECT_EQ(got->updated_at_ms, 20);
  EXPECT_EQ(store_->environments().save_scene_state(e->id, "{not json", 1, 40).error().code,
            "invalid_argument");
  EXPECT_EQ(store_->environments().create({"lab-1", "default", 1, 0}).error().code, "conflict");
}

TEST_P(RepositoriesTest, SlotsAppointmentsLinksAndQueue) {
  auto f = make_session(*store_);
  auto slot = store_->schedule().create_slot({f.study_id, f.environment_id, 1000, 2000, 1});
  ASSERT_TRUE(slot.ok()) << slot.error().to_string();
  auto other = store_->users().create({std::nullopt, "other", Role::participant, {}, false, 0});
  ASSERT_TRUE(other.ok());

  auto a = store_->schedule().book_slot(slot->id, f.user_id, 500);
  ASSERT_TRUE(a.ok()) << a.error().to_string();
  EXPECT_EQ(store_->schedule().book_slot(slot->id, other->id, 501).error().code, "conflict");
  EXPECT_EQ(store_->schedule().get_slot(slot->id)->booked, 1);
  EXPECT_EQ(store_->schedule().delete_slot(slot->id).error().code, "conflict");

  // Inside the slot window only.
  EXPECT_TRUE(store_->schedule().current_appointment(f.study_id, f.user_id, 1000).ok());
  EXPECT_TRUE(store_->schedule().current_appointment(f.study_id, f.user_id, 1999).ok());
  EXPECT_EQ(store_->schedule().current_appointment(f.study_id, f.user_id, 2000).error().code,
            "not_found");
  EXPECT_EQ(store_->schedule().current_appointment(f.study_id, f.user_id, 999).error().code,
            "not_found");
  EXPECT_EQ(store_->schedule().list_slots(f.study_id, 0, 1500)->size(), 1u);
  EXPECT_EQ(store_->schedule().list_slots(f.study_id, 2000, 3000)->size(), 0u);

  ASSERT_TRUE(store_->schedule().cancel_appointment(a->id).ok());
  EXPECT_TRUE(store_->schedule().book_slot(slot->id, other->id, 502).ok());
  EXPECT_EQ(store_->schedule().appointments_of_user(other->id)->size(), 1u);

  // One-time links.
  auto link = store_->schedule().create_link(f.study_id, "linkhash", 100, 10'000);
  ASSERT_TRUE(link.ok());
  auto claimed = store_->schedule().claim_link("linkhash", f.user_id, 200);
  ASSERT_TRUE(claimed.ok()) << claimed.error().to_string();
  EXPECT_EQ(*claimed->used_at_ms, 200);
  EXPECT_EQ(*claimed->user_id, f.user_id);
  EXPECT_EQ(store_->schedule().claim_link("linkhash", other->id, 300).error().code, "conflict");
  EXPECT_EQ(store_->schedule().claim_link("missing", std::nullopt, 300).error().code, "not_found");
  ASSERT_TRUE(store_->schedule().create_link(f.study_id, "late", 100, 150).ok());
  EXPECT_EQ(store_->schedule().claim_link("late", std::nullopt, 150).error().code, "not_found");
  ASSERT_TRUE(store_->schedule().set_link_completion_code(link->id, "GL-7F3A").ok());
  EXPECT_EQ(*store_->schedule().list_links(f.study_id)->front().completion_code, "GL-7F3A");

  // Walk-in queue: FIFO, one waiting entry per user.
  auto q1 = store_->schedule().join_queue(f.study_id, f.user_id, 10);
  auto q2 = store_->schedule().join_queue(f.study_id, other->id, 11);
  ASSERT_TRUE(q1.ok() && q2.ok());
  EXPECT_EQ(store_->schedule().join_queue(f.study_id, f.user_id, 12).error().code, "conflict");
  EXPECT_EQ(store_->schedule().queue_position(q1->id).value(), 0);
  EXPECT_EQ(store_->schedule().queue_position(q2->id).value(), 1);
  auto next = store_->schedule().assign_next(f.study_id, f.environment_id, 20);
  ASSERT_TRUE(next.ok());
  EXPECT_EQ(next->id, q1->id);
  EXPECT_EQ(next->status, QueueStatus::assigned);
  EXPECT_EQ(*next->environment_id, f.environment_id);
  EXPECT_EQ(store_->schedule().queue_position(q2->id).value(), 0);
  ASSERT_TRUE(store_->schedule().leave_queue(q2->id, 30).ok());
  EXPECT_EQ(store_->schedule().assign_next(f.study_id, f.environment_id, 40).error().code,
            "not_found");
}

TEST_P(RepositoriesTest, SessionsProgressEndAndLeaderboard) {
  auto f = make_session(*store_);
  ASSERT_TRUE(store_->sessions().update_progress(f.session_id, 240, {3, 1, 2, 1}).ok());
  ASSERT_TRUE(store_->sessions().end(f.session_id, 9000, SessionStatus::completed, "CODE1").ok());
  EXPECT_EQ(store_->sessions().end(f.session_id, 9001, SessionStatus::aborted, {}).error().code,
            "conflict");
  EXPECT_EQ(store_->sessions().update_progress(f.session_id, 1, {}).error().code, "conflict");
  auto s = store_->sessions().get(f.session_id);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->score, 240);
  EXPECT_EQ(s->measures.successful_pickups, 3);
  EXPECT_EQ(s->measures.failed_placements, 1);
  EXPECT_EQ(s->status, SessionStatus::completed);
  EXPECT_EQ(*s->completion_code, "CODE1");

  auto u2 = store_->users().create({std::nullopt, "second", Role::participant, {}, false, 0});
  NewParticipantSession ps{u2->id, f.study_id, f.condition_id, f.environment_id, {}, {}, 3000};
  auto s2 = store_->sessions().start(ps);
  ASSERT_TRUE(s2.ok());
  ASSERT_TRUE(store_->sessions().update_progress(s2->id, 500, {5, 0, 5, 0}).ok());
  auto board = store_->sessions().leaderboard(f.study_id, 10);
  ASSERT_TRUE(board.ok());
  ASSERT_EQ(board->size(), 2u);
  EXPECT_EQ((*board)[0], std::make_pair(u2->id, std::int64_t{500}));
  EXPECT_EQ(store_->sessions().list_by_study(f.study_id, 0, 100)->size(), 2u);
  EXPECT_EQ(store_->sessions().count_by_user_in_study(f.user_id, f.study_id).value(), 1);

  // A condition of another study is rejected.
  auto other_study = store_->studies().create_study({.name = "other"});
  auto other_cond =
      store_->studies().create_condition({other_study->id, "c", FeedbackLevel::none, "d"});
  ps.condition_id = other_cond->id;
  auto bad = store_->sessions().start(ps);
  EXPECT_EQ(bad.error().code, "invalid_argument");
  EXPECT_EQ(bad.error().field, "condition_id");
}

TEST_P(RepositoriesTest, EventLogIsAppendOnlyAndOrdered) {
  auto f = make_session(*store_);
  std::vector<std::int64_t> ids;
  // Times deliberately out of order: the log order is the append order.
  for (int i = 0; i < 50; ++i) {
    auto id = store_->events().append({f.session_id, 5000 - i,
                                       i % 2 ? "pickup_failed" : "pickup_succeeded",
                                       R"({"i":)" + std::to_string(i) + "}"});
    ASSERT_TRUE(id.ok()) << id.error().to_string();
    ids.push_back(*id);
  }
  for (std::size_t i = 1; i < ids.size(); ++i) EXPECT_GT(ids[i], ids[i - 1]);
  auto page1 = store_->events().list_session(f.session_id, 0, 20);
  ASSERT_TRUE(page1.ok());
  ASSERT_EQ(page1->size(), 20u);
  auto page2 = store_->events().list_session(f.session_id, page1->back().id, 100);
  ASSERT_EQ(page2->size(), 30u);
  EXPECT_EQ(page2->back().payload_json, R"({"i":49})");
  EXPECT_EQ((*page1)[3].time_ms, 4997);
  EXPECT_EQ(store_->events().list_study(f.study_id, 0, 1000)->size(), 50u);

  // Not even raw SQL on the same database can rewrite history (triggers).
  EXPECT_FALSE(db_.exec_raw("UPDATE events SET type = 'x'"));
  EXPECT_FALSE(db_.exec_raw("DELETE FROM events"));
  if (!sqlite()) {
    EXPECT_FALSE(db_.exec_raw("TRUNCATE events"));
  }
  EXPECT_EQ(store_->events().list_session(f.session_id, 0, 100)->size(), 50u);
}

TEST_P(RepositoriesTest, DemonstrationRoundTripWithGroundTruthApart) {
  auto f = make_session(*store_);
  NewDemonstration d = make_demo(f.session_id, 3, 3000, 40'000);
  d.label.reset();  // the participant names it later
  auto id = store_->demonstrations().add(d);
  ASSERT_TRUE(id.ok()) << id.error().to_string();

  auto got = store_->demonstrations().get(*id);
  ASSERT_TRUE(got.ok()) << got.error().to_string();
  const auto& s = got->summary;
  EXPECT_EQ(s.session_id, f.session_id);
  EXPECT_EQ(s.user_id, f.user_id);  // copied from the session
  EXPECT_EQ(s.study_id, f.study_id);
  EXPECT_EQ(s.condition_id, f.condition_id);
  EXPECT_EQ(s.environment_id, f.environment_id);
  EXPECT_FALSE(s.label);
  EXPECT_EQ(s.arm, Arm::left);
  EXPECT_EQ(s.gripper_pose.frame, "base_link");
  EXPECT_DOUBLE_EQ(s.gripper_pose.position.y, 0.30000000000000004);
  EXPECT_DOUBLE_EQ(s.gripper_pose.orientation.y, 0.7071067811865476);
  EXPECT_EQ(s.point_count, 3000);
  ASSERT_EQ(got->cloud.points.size(), 3000u);
  EXPECT_EQ(got->cloud.points[1234].x, d.cloud.points[1234].x);
  EXPECT_EQ(got->cloud.points[1234].g, d.cloud.points[1234].g);
  EXPECT_EQ(got->head_image_jpeg, d.head_image_jpeg);
  EXPECT_EQ(got->left_finger.values, d.left_finger.values);
  EXPECT_EQ(got->right_finger.rows, 5);

  ASSERT_TRUE(store_->demonstrations().set_label(*id, "rubber duck").ok());
  EXPECT_EQ(*store_->demonstrations().get(*id)->summary.label, "rubber duck");

  auto truth = store_->demonstrations().ground_truth(*id);
  ASSERT_TRUE(truth.ok());
  EXPECT_EQ(truth->object_id, "obj3");
  EXPECT_DOUBLE_EQ(truth->object_pose.position.z, 0.75);

  NewDemonstration no_truth = make_demo(f.session_id, 4);
  no_truth.ground_truth.reset();
  auto id2 = store_->demonstrations().add(no_truth);
  ASSERT_TRUE(id2.ok());
  EXPECT_EQ(store_->demonstrations().ground_truth(*id2).error().code, "not_found");

  DemonstrationFilter filter;
  filter.study_id = f.study_id;
  EXPECT_EQ(store_->demonstrations().list(filter)->size(), 2u);
  filter.label = "rubber duck";
  auto duck = store_->demonstrations().list(filter);
  ASSERT_EQ(duck->size(), 1u);
  EXPECT_EQ(duck->front().id, *id);
  filter.label.reset();
  filter.only_labelled = true;
  EXPECT_EQ(store_->demonstrations().count(filter).value(), 2);
}

TEST_P(RepositoriesTest, ModelsGraspsMergePairsAndRuns) {
  auto f = make_session(*store_);
  auto demo_a = store_->demonstrations().add(make_demo(f.session_id, 1));
  auto demo_b = store_->demonstrations().add(make_demo(f.session_id, 2));
  ASSERT_TRUE(demo_a.ok() && demo_b.ok());

  auto run = store_->runs().create({"build_models", R"({"delta_m":0.005})", RunStatus::queued, 5});
  ASSERT_TRUE(run.ok()) << run.error().to_string();
  ASSERT_TRUE(store_->runs().set_status(run->id, RunStatus::running, 10).ok());
  EXPECT_EQ(*store_->runs().get(run->id)->started_at_ms, 10);

  NewObjectModel m;
  m.label = "bowl";
  m.cloud = make_demo(f.session_id, 9, 800).cloud;
  m.cloud.frame = "model";
  m.parent_run_id = run->id;
  m.metadata_json = R"({"merged":[1,2]})";
  auto model = store_->models().create_model(m);
  ASSERT_TRUE(model.ok()) << model.error().to_string();
  EXPECT_EQ(model->summary.point_count, 800);
  EXPECT_EQ(model->cloud.frame, "model");

  NewModelGrasp g;
  g.model_id = model->summary.id;
  g.pose.frame = "model";
  g.pose.position = {0.01, 0.02, 0.1};
  g.source_demonstration_id = *demo_a;
  auto grasp = store_->models().add_grasp(g);
  ASSERT_TRUE(grasp.ok()) << grasp.error().to_string();
  ASSERT_TRUE(store_->models().record_grasp_attempt(grasp->id, true).ok());
  ASSERT_TRUE(store_->models().record_grasp_attempt(grasp->id, false).ok());
  auto after = store_->models().record_grasp_attempt(grasp->id, true);
  ASSERT_TRUE(after.ok());
  EXPECT_EQ(after->attempts, 3);
  EXPECT_EQ(after->successes, 2);
  EXPECT_EQ(store_->models().set_grasp_counts(grasp->id, 1, 2).error().code, "invalid_argument");
  auto grasps = store_->models().list_grasps(model->summary.id);
  ASSERT_EQ(grasps->size(), 1u);
  EXPECT_EQ(grasps->front().pose.frame, "model");
  EXPECT_EQ(*grasps->front().source_demonstration_id, *demo_a);

  auto pair = store_->models().add_merge_pair({{CloudKind::demonstration, *demo_a},
                                               {CloudKind::model, model->summary.id},
                                               R"({"overlap":0.8})",
                                               MergeLabel::unknown,
                                               LabelSource::researcher,
                                               50});
  ASSERT_TRUE(pair.ok()) << pair.error().to_string();
  EXPECT_EQ(pair->b.kind, CloudKind::model);
  ASSERT_TRUE(store_->models()
                  .set_merge_label(pair->id, MergeLabel::yes, LabelSource::simulation, 60)
                  .ok());
  auto yes = store_->models().list_merge_pairs(MergeLabel::yes, 0, 10);
  ASSERT_EQ(yes->size(), 1u);
  EXPECT_EQ(yes->front().source, LabelSource::simulation);
  EXPECT_EQ(store_->models().list_merge_pairs(MergeLabel::no, 0, 10)->size(), 0u);
  EXPECT_FALSE(pair->b_to_a.has_value());  // stored without a registration
  // with the registration's transform of b onto a: every field round-trips
  NewMergePair registered{{CloudKind::demonstration, *demo_a},
                          {CloudKind::demonstration, *demo_a},
                          "{}",
                          MergeLabel::unknown,
                          LabelSource::simulation,
                          70};
  registered.b_to_a =
      Pose{{0.012, -0.034, 0.0056}, {0.9238795325112867, 0, 0, 0.3826834323650898}, "base_link"};
  auto with_t = store_->models().add_merge_pair(registered);
  ASSERT_TRUE(with_t.ok()) << with_t.error().to_string();
  auto read_t = store_->models().get_merge_pair(with_t->id);
  ASSERT_TRUE(read_t.ok());
  ASSERT_TRUE(read_t->b_to_a.has_value());
  EXPECT_EQ(read_t->b_to_a->frame, "base_link");
  EXPECT_DOUBLE_EQ(read_t->b_to_a->position.x, 0.012);
  EXPECT_DOUBLE_EQ(read_t->b_to_a->position.y, -0.034);
  EXPECT_DOUBLE_EQ(read_t->b_to_a->position.z, 0.0056);
  EXPECT_DOUBLE_EQ(read_t->b_to_a->orientation.w, 0.9238795325112867);
  EXPECT_DOUBLE_EQ(read_t->b_to_a->orientation.z, 0.3826834323650898);
  // a transform that is not rigid is refused, naming the field
  registered.b_to_a->orientation = {2, 0, 0, 0};
  EXPECT_EQ(store_->models().add_merge_pair(registered).error().field, "b_to_a.orientation");
  auto bad_ref = store_->models().add_merge_pair(
      {{CloudKind::demonstration, 999}, {CloudKind::model, 1}, "{}", {}, {}, 0});
  EXPECT_EQ(bad_ref.error().code, "not_found");

  std::vector<std::uint8_t> blob(100'000, 7);
  ASSERT_TRUE(store_->runs().finish(run->id, RunStatus::succeeded, 99, "# report", blob).ok());
  auto done = store_->runs().get(run->id);
  EXPECT_EQ(done->status, RunStatus::succeeded);
  EXPECT_EQ(done->report_blob, blob);
  EXPECT_EQ(store_->runs().list(10)->front().report_text, "# report");

  // Deleting a model takes its grasps; the merge pair keeps its other side.
  ASSERT_TRUE(store_->models().delete_model(model->summary.id).ok());
  EXPECT_EQ(store_->models().list_grasps(model->summary.id)->size(), 0u);
  EXPECT_EQ(store_->models().get_merge_pair(pair->id)->b.id, 0);
  EXPECT_EQ(store_->models().get_merge_pair(pair->id)->a.id, *demo_a);
}

TEST_P(RepositoriesTest, TransactionRollsBackEverythingOnError) {
  auto f = make_session(*store_);
  Status st = store_->transaction([&]() -> Status {
    if (auto e = store_->events().append({f.session_id, 1, "a", "{}"}); !e.ok()) return e.error();
    if (auto d = store_->demonstrations().add(make_demo(f.session_id, 1)); !d.ok())
      return d.error();
    return make_error("conflict", "changed my mind");
  });
  EXPECT_EQ(st.error().code, "conflict");
  EXPECT_EQ(store_->events().list_session(f.session_id, 0, 10)->size(), 0u);
  EXPECT_EQ(store_->demonstrations().count({}).value(), 0);

  st = store_->transaction([&]() -> Status {
    if (auto e = store_->events().append({f.session_id, 1, "a", "{}"}); !e.ok()) return e.error();
    // A failing inner write rolls back only its savepoint.
    Status inner = store_->transaction([&]() -> Status {
      return store_->events().append({f.session_id, 2, "BAD TYPE", "{}"}).ok()
                 ? ok_status()
                 : make_error("invalid_argument", "bad");
    });
    EXPECT_FALSE(inner.ok());
    return ok_status();
  });
  EXPECT_TRUE(st.ok());
  EXPECT_EQ(store_->events().list_session(f.session_id, 0, 10)->size(), 1u);
}

INSTANTIATE_TEST_SUITE_P(, RepositoriesTest,
                         ::testing::Values(Backend::sqlite, Backend::postgresql),
                         testing::backend_name);

TEST(OpenStoreTest, LocationStringsChooseTheBackend) {
  TempDir dir;
  auto s = open_store("sqlite:" + dir.file("x.db"));
  ASSERT_TRUE(s.ok()) << s.error().to_string();
  EXPECT_EQ((*s)->backend(), "sqlite");
  auto plain = open_store(dir.file("y.db"));
  ASSERT_TRUE(plain.ok()) << plain.error().to_string();
  EXPECT_EQ((*plain)->backend(), "sqlite");
  // A password in the URL is refused, and the message does not repeat it.
  for (const char* url : {"postgresql://lab:s3cret-pw@127.0.0.1:1/grasplab",
                          "postgres://lab@127.0.0.1:1/grasplab?password=s3cret-pw"}) {
    auto pg = open_store(url);
    ASSERT_FALSE(pg.ok());
    EXPECT_EQ(pg.error().code, "invalid_argument");
    EXPECT_EQ(pg.error().message.find("s3cret-pw"), std::string::npos) << pg.error().message;
    EXPECT_NE(pg.error().message.find("PGPASSFILE"), std::string::npos);
    EXPECT_EQ(redact_location(url).find("s3cret-pw"), std::string::npos);
  }
  EXPECT_EQ(redact_location("postgresql://lab:pw@db.example:5433/grasplab"),
            "postgresql://lab@db.example:5433/grasplab");
  // Nothing listens on port 1: io_error naming the server, not a crash.
  auto down = open_store("postgresql://lab@127.0.0.1:1/grasplab?connect_timeout=2");
  ASSERT_FALSE(down.ok());
  EXPECT_EQ(down.error().code, "io_error");
  EXPECT_EQ(open_store("postgresql://lab@[::1/x").error().code, "invalid_argument");
  auto bad = open_sqlite_store(dir.file("no/such/dir/x.db"));
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, "io_error");
}

TEST(OpenStoreTest, NotADatabaseIsCorrupt) {
  TempDir dir;
  {
    std::ofstream f(dir.file("junk.db"));
    f << std::string(8192, 'x');
  }
  auto s = open_sqlite_store(dir.file("junk.db"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, "corrupt");
}

}  // namespace
}  // namespace grasplab::storage
