// Crowd platform settings of a study and participant records (platform
// ids, attempts, consent), on both backends: a real SQLite file and a real
// PostgreSQL database (parameterised: /sqlite, /postgresql), and their
// place in the exports.
#include <gtest/gtest.h>

#include <sstream>

#include "grasplab/storage/export.hpp"
#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::Backend;
using testing::TestDb;

class CrowdStorageTest : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override {
    GL_REQUIRE_PG(GetParam());
    store_ = db_.open();
    ASSERT_NE(store_, nullptr);
  }
  std::int64_t user(const std::string& name) {
    NewUser u;
    u.username = name;
    u.anonymous = true;
    auto r = store_->users().create(u);
    EXPECT_TRUE(r.ok()) << r.error().to_string();
    return r.ok() ? r->id : 0;
  }
  Study study(const std::string& name) {
    NewStudy ns;
    ns.name = name;
    ns.platform = CrowdPlatform::prolific;
    ns.completion_redirect = "https://app.prolific.com/submissions/complete?cc={code}";
    ns.repeat_rule = RepeatRule::refuse;
    ns.consent_text = "I agree to take part.";
    auto r = store_->studies().create_study(ns);
    EXPECT_TRUE(r.ok()) << r.error().to_string();
    return r.ok() ? *r : Study{};
  }
  TestDb db_{GetParam()};
  std::unique_ptr<Store> store_;
};

TEST_P(CrowdStorageTest, StudyCrowdSettingsRoundTripAndOpenTokenIsUnique) {
  Study s = study("crowd");
  EXPECT_EQ(s.platform, CrowdPlatform::prolific);
  EXPECT_EQ(s.repeat_rule, RepeatRule::refuse);
  EXPECT_EQ(s.consent_text, "I agree to take part.");
  EXPECT_FALSE(s.open_token.has_value());
  s.platform = CrowdPlatform::mturk;
  s.repeat_rule = RepeatRule::allow;
  s.open_token = "abcdefghijklmnop_QRS-12";
  ASSERT_TRUE(store_->studies().update_study(s).ok());
  auto got = store_->studies().get_study(s.id);
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->platform, CrowdPlatform::mturk);
  EXPECT_EQ(got->repeat_rule, RepeatRule::allow);
  EXPECT_EQ(got->open_token.value_or(""), "abcdefghijklmnop_QRS-12");
  auto by_token = store_->studies().find_study_by_open_token("abcdefghijklmnop_QRS-12");
  ASSERT_TRUE(by_token.ok());
  EXPECT_EQ(by_token->id, s.id);
  EXPECT_EQ(store_->studies().find_study_by_open_token("abcdefghijklmnop_QRS-13").error().code,
            "not_found");

  Study other = study("other");
  other.open_token = s.open_token;
  auto dup = store_->studies().update_study(other);
  ASSERT_FALSE(dup.ok());
  EXPECT_EQ(dup.error().code, "conflict");
  EXPECT_EQ(dup.error().field, "open_token");

  other.open_token = "short";
  EXPECT_EQ(store_->studies().update_study(other).error().field, "open_token");
  other.open_token = "has spaces in it, too many";
  EXPECT_EQ(store_->studies().update_study(other).error().field, "open_token");
  other.open_token.reset();
  for (const char* bad : {"ftp://example.org/{code}", "https://exa mple.org/?c={code}",
                          "javascript:alert(1)", "https://example.org/\"{code}"}) {
    other.completion_redirect = bad;
    auto r = store_->studies().update_study(other);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().code, "invalid_argument") << bad;
    EXPECT_EQ(r.error().field, "completion_redirect") << bad;
  }
  other.completion_redirect = std::string("https://example.org/") + std::string(3000, 'a');
  EXPECT_EQ(store_->studies().update_study(other).error().field, "completion_redirect");
}

TEST_P(CrowdStorageTest, PlatformParticipantsHaveOneRecordPerAttempt) {
  Study s = study("crowd");
  const std::int64_t a = user("anon-a"), b = user("anon-b"), c = user("anon-c");
  StudyParticipant p;
  p.study_id = s.id;
  p.user_id = a;
  p.platform = CrowdPlatform::prolific;
  p.platform_pid = "5f1a2b3c4d5e6f7a8b9c0d1e";
  p.platform_study_id = "study-1";
  p.platform_session_id = "sess-1";
  p.created_at_ms = 10;
  auto first = store_->studies().add_participant(p);
  ASSERT_TRUE(first.ok()) << first.error().to_string();
  EXPECT_EQ(first->attempt, 1);
  EXPECT_EQ(first->consent, ConsentState::pending);
  EXPECT_EQ(first->platform_session_id.value_or(""), "sess-1");

  // the same platform id again as attempt 1: refused, whoever the user is
  p.user_id = b;
  auto again = store_->studies().add_participant(p);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, "conflict");
  // attempt 0 takes the next one
  p.attempt = 0;
  auto second = store_->studies().add_participant(p);
  ASSERT_TRUE(second.ok()) << second.error().to_string();
  EXPECT_EQ(second->attempt, 2);
  auto latest = store_->studies().find_platform_participant(s.id, "5f1a2b3c4d5e6f7a8b9c0d1e");
  ASSERT_TRUE(latest.ok());
  EXPECT_EQ(latest->user_id, b);
  EXPECT_EQ(store_->studies().find_platform_participant(s.id, "nobody").error().code, "not_found");

  // a user has one record per study
  p.platform_pid = "another";
  p.attempt = 1;
  EXPECT_EQ(store_->studies().add_participant(p).error().code, "conflict");

  // bad ids are named
  p.user_id = c;
  p.platform_pid = "has space";
  auto bad = store_->studies().add_participant(p);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, "invalid_argument");
  EXPECT_EQ(bad.error().field, "platform_pid");
  p.platform_pid = std::string(kMaxPlatformId + 1, 'x');
  EXPECT_EQ(store_->studies().add_participant(p).error().field, "platform_pid");
  p.platform_pid = "ok";
  p.platform_session_id = "<script>";
  EXPECT_EQ(store_->studies().add_participant(p).error().field, "platform_session_id");

  // consent: recorded on the record, or a new platform-less record
  ASSERT_TRUE(store_->studies().set_consent(s.id, a, ConsentState::accepted, 50).ok());
  ASSERT_TRUE(store_->studies().set_consent(s.id, c, ConsentState::declined, 60).ok());
  auto ca = store_->studies().get_participant(s.id, a);
  ASSERT_TRUE(ca.ok());
  EXPECT_EQ(ca->consent, ConsentState::accepted);
  EXPECT_EQ(ca->consent_at_ms.value_or(0), 50);
  auto cc = store_->studies().get_participant(s.id, c);
  ASSERT_TRUE(cc.ok());
  EXPECT_EQ(cc->consent, ConsentState::declined);
  EXPECT_EQ(cc->platform, CrowdPlatform::none);
  EXPECT_FALSE(cc->platform_pid.has_value());
  EXPECT_EQ(store_->studies().set_consent(s.id, 9999, ConsentState::accepted, 1).error().code,
            "not_found");
  auto all = store_->studies().list_participants(s.id);
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all->size(), 3u);
  EXPECT_EQ((*all)[0].user_id, a);
}

TEST_P(CrowdStorageTest, ExportsCarryThePlatformIds) {
  Study s = study("crowd");
  auto cond = store_->studies().create_condition({s.id, "none", FeedbackLevel::none, "default"});
  ASSERT_TRUE(cond.ok());
  NewEnvironment ne;
  ne.name = "env";
  auto env = store_->environments().create(ne);
  ASSERT_TRUE(env.ok());
  const std::int64_t a = user("anon-a");
  StudyParticipant p;
  p.study_id = s.id;
  p.user_id = a;
  p.platform = CrowdPlatform::prolific;
  p.platform_pid = "PID-123";
  p.platform_study_id = "STUDY-9";
  p.platform_session_id = "SESSION-7";
  ASSERT_TRUE(store_->studies().add_participant(p).ok());
  NewParticipantSession ns;
  ns.user_id = a;
  ns.study_id = s.id;
  ns.condition_id = cond->id;
  ns.environment_id = env->id;
  ns.started_at_ms = 1000;
  auto sess = store_->sessions().start(ns);
  ASSERT_TRUE(sess.ok()) << sess.error().to_string();
  NewEvent e;
  e.session_id = sess->id;
  e.time_ms = 1001;
  e.type = "session_start";
  e.payload_json = "{}";
  ASSERT_TRUE(store_->events().append(e).ok());

  std::ostringstream metrics, events;
  ASSERT_TRUE(export_participant_metrics_csv(*store_, s.id, metrics).ok());
  ASSERT_TRUE(export_events_csv(*store_, s.id, events).ok());
  const std::string m = metrics.str(), ev = events.str();
  EXPECT_NE(m.find(",platform,platform_pid,platform_study_id,platform_session_id,consent\r\n"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find(",prolific,PID-123,STUDY-9,SESSION-7,pending\r\n"), std::string::npos) << m;
  EXPECT_NE(ev.find("payload_json,platform_pid\r\n"), std::string::npos) << ev;
  EXPECT_NE(ev.find(",{},PID-123\r\n"), std::string::npos) << ev;
}

INSTANTIATE_TEST_SUITE_P(, CrowdStorageTest,
                         ::testing::Values(Backend::sqlite, Backend::postgresql),
                         testing::backend_name);

}  // namespace
}  // namespace grasplab::storage
