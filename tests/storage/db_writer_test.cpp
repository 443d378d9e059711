// DbWriter: results after COMMIT, ordering, per-job rollback inside a group
// commit, busy on a full queue, errors of a locked database; on both
// backends (parameterised: /sqlite, /postgresql).
#include "grasplab/storage/db_writer.hpp"

#include <gtest/gtest.h>
#include <libpq-fe.h>
#include <sqlite3.h>

#include <atomic>
#include <latch>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::Backend;
using testing::make_demo;
using testing::make_session;
using testing::TestDb;

class DbWriterTest : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override { GL_REQUIRE_PG(GetParam()); }
  std::unique_ptr<Store> open(const StoreOptions& o = {}) { return db_.open(o); }
  TestDb db_{GetParam(), "w.db"};
};

TEST_P(DbWriterTest, DemonstrationIsReadableByAnotherConnectionWhenAcknowledged) {
  auto reader = open();
  ASSERT_NE(reader, nullptr);
  auto f = make_session(*reader);
  DbWriter w(open());
  for (std::uint32_t i = 0; i < 20; ++i) {
    auto id = w.submit_demonstration(make_demo(f.session_id, i)).get();
    ASSERT_TRUE(id.ok()) << id.error().to_string();
    // Acknowledged means committed: a separate connection sees it at once.
    auto got = reader->demonstrations().get(*id);
    ASSERT_TRUE(got.ok()) << got.error().to_string();
    EXPECT_EQ(*got->summary.label, "object_" + std::to_string(i));
  }
  EXPECT_EQ(w.stats().jobs_ok, 20u);
  // The deducing form of submit.
  auto n = w.submit([&](Store& s) { return s.demonstrations().count({}); }).get();
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 20);
}

TEST_P(DbWriterTest, FailingJobRollsBackOnlyItselfWithinABatch) {
  auto reader = open();
  auto f = make_session(*reader);
  DbWriter w(open(), {.queue_capacity = 100, .max_batch = 50});
  // Hold the writer on a first job so the next ones queue up into one batch.
  std::latch go(1);
  auto gate = w.submit<int>([&](Store&) -> Result<int> {
    go.wait();
    return 0;
  });
  std::vector<std::future<Result<std::int64_t>>> futures;
  for (int i = 0; i < 30; ++i) {
    NewEvent e{f.session_id, i, i == 13 ? "BAD TYPE" : "tick", "{}"};
    futures.push_back(w.submit_event(e));
  }
  // A job that writes, then fails: its own write must vanish.
  auto partial = w.submit<int>([&](Store& s) -> Result<int> {
    auto ok = s.events().append({f.session_id, 99, "partial", "{}"});
    if (!ok.ok()) return ok.error();
    return make_error("conflict", "second half failed");
  });
  go.count_down();
  ASSERT_TRUE(gate.get().ok());
  std::int64_t last = 0;
  for (int i = 0; i < 30; ++i) {
    auto r = futures[i].get();
    if (i == 13) {
      ASSERT_FALSE(r.ok());
      EXPECT_EQ(r.error().field, "type");
      continue;
    }
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    EXPECT_GT(*r, last);  // submission order
    last = *r;
  }
  EXPECT_EQ(partial.get().error().code, "conflict");
  auto events = reader->events().list_session(f.session_id, 0, 1000);
  ASSERT_EQ(events->size(), 29u);
  for (const auto& e : *events) EXPECT_NE(e.type, "partial");
  EXPECT_LT(w.stats().commits, 30u);  // grouped
}

TEST_P(DbWriterTest, FullQueueAnswersBusyImmediately) {
  auto reader = open();
  auto f = make_session(*reader);
  DbWriter w(open(), {.queue_capacity = 4, .max_batch = 1});
  std::latch go(1);
  std::atomic<bool> running{false};
  auto gate = w.submit<int>([&](Store&) -> Result<int> {
    running = true;
    go.wait();
    return 0;
  });
  // Wait until the gate job is running (off the queue).
  while (!running) std::this_thread::yield();
  std::vector<std::future<Result<std::int64_t>>> accepted;
  for (int i = 0; i < 4; ++i) accepted.push_back(w.submit_event({f.session_id, i, "tick", "{}"}));
  const auto t0 = std::chrono::steady_clock::now();
  auto rejected = w.submit_event({f.session_id, 9, "tick", "{}"});
  ASSERT_EQ(rejected.wait_for(std::chrono::seconds(0)), std::future_status::ready);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(100));
  EXPECT_EQ(rejected.get().error().code, "busy");
  go.count_down();
  for (auto& a : accepted) EXPECT_TRUE(a.get().ok());
  EXPECT_EQ(w.stats().rejected_busy, 1u);
}

TEST_P(DbWriterTest, LockedDatabaseGivesBusyAndTheWriterRecovers) {
  auto reader = open();
  auto f = make_session(*reader);
  StoreOptions o;
  o.sqlite.busy_timeout_ms = 100;
  o.pg.lock_timeout_ms = 100;
  DbWriter w(open(o));
  // Another connection holds the lock a write needs: SQLite's write lock,
  // or PostgreSQL's table lock on events.
  sqlite3* raw = nullptr;
  PGconn* pg = nullptr;
  if (GetParam() == Backend::sqlite) {
    ASSERT_EQ(sqlite3_open(db_.sqlite_path().c_str(), &raw), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(raw, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr), SQLITE_OK);
  } else {
    pg = PQconnectdb(db_.location().c_str());
    ASSERT_EQ(PQstatus(pg), CONNECTION_OK);
    PGresult* res = PQexec(pg, "BEGIN; LOCK TABLE events IN ACCESS EXCLUSIVE MODE");
    ASSERT_EQ(PQresultStatus(res), PGRES_COMMAND_OK) << PQresultErrorMessage(res);
    PQclear(res);
  }
  auto r = w.submit_event({f.session_id, 1, "tick", "{}"}).get();
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "busy");
  if (raw) {
    sqlite3_exec(raw, "ROLLBACK", nullptr, nullptr, nullptr);
    sqlite3_close(raw);
  }
  if (pg) PQfinish(pg);  // ends its transaction and the lock
  EXPECT_TRUE(w.submit_event({f.session_id, 2, "tick", "{}"}).get().ok());
}

TEST_P(DbWriterTest, CallbacksThrowingJobsAndStop) {
  auto reader = open();
  auto f = make_session(*reader);
  auto w = std::make_unique<DbWriter>(open());
  std::atomic<int> called{0};
  std::promise<Status> seen;
  ASSERT_TRUE(w->submit_with_callback(
                   [&](Store& s) -> Status {
                     auto r = s.events().append({f.session_id, 1, "cb", "{}"});
                     return r.ok() ? ok_status() : Status(r.error());
                   },
                   [&](const Status& st) {
                     ++called;
                     seen.set_value(st);
                     throw std::runtime_error("callback throws; loop must survive");
                   })
                  .ok());
  EXPECT_TRUE(seen.get_future().get().ok());
  auto thrown = w->submit<int>([](Store&) -> Result<int> { throw std::runtime_error("boom"); });
  EXPECT_EQ(thrown.get().error().code, "internal");
  // Queued work still completes on stop; later submits are refused.
  auto last = w->submit_event({f.session_id, 3, "last", "{}"});
  w->stop();
  EXPECT_TRUE(last.get().ok());
  EXPECT_EQ(w->submit_event({f.session_id, 4, "late", "{}"}).get().error().code, "busy");
  EXPECT_EQ(called.load(), 1);
  EXPECT_EQ(reader->events().list_session(f.session_id, 0, 10)->size(), 2u);
}

INSTANTIATE_TEST_SUITE_P(, DbWriterTest, ::testing::Values(Backend::sqlite, Backend::postgresql),
                         testing::backend_name);

}  // namespace
}  // namespace grasplab::storage
