// The atomic rules of docs/storage.md across real processes on one
// database, on both backends (/sqlite, /postgresql): forked children, each
// with its own Store, start their racing calls together (a pipe barrier:
// every child connects, reports ready, then blocks until the parent opens
// the gate), so the calls overlap even on a loaded 2-core machine.
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <functional>
#include <random>
#include <set>
#include <thread>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::Backend;
using testing::make_session;
using testing::TestDb;

// A child's job: its index and its own Store; returns the values to report
// (ids won, counts ...) or an error (the child then exits 1).
using ChildFn = std::function<Result<std::vector<std::int64_t>>(int, Store&)>;

struct ChildResults {
  std::vector<std::vector<std::int64_t>> values;  // per child
  std::string error;                              // "" when every child succeeded
};

bool read_all(int fd, void* buf, std::size_t n) {
  auto* p = static_cast<char*>(buf);
  while (n > 0) {
    const ssize_t r = read(fd, p, n);
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

bool write_all(int fd, const void* buf, std::size_t n) {
  const auto* p = static_cast<const char*>(buf);
  while (n > 0) {
    const ssize_t r = write(fd, p, n);
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

// Forks n children on location; no Store of the parent is open across
// fork(). Each child: open, report ready, wait for the gate, run fn, write
// "count, values..." to its result pipe.
// after_gate runs in the parent once the gate is open (after every fork).
ChildResults run_children(const std::string& location, int n, const ChildFn& fn,
                          const StoreOptions& options = {},
                          const std::function<void()>& after_gate = {}) {
  ChildResults out;
  int ready[2], gate[2];
  if (pipe(ready) != 0 || pipe(gate) != 0) return {{}, "pipe failed"};
  std::vector<pid_t> kids;
  std::vector<int> result_fds;
  for (int i = 0; i < n; ++i) {
    int res[2];
    if (pipe(res) != 0) return {{}, "pipe failed"};
    const pid_t pid = fork();
    if (pid < 0) return {{}, "fork failed"};
    if (pid == 0) {
      close(ready[0]);
      close(gate[1]);
      close(res[0]);
      auto s = open_store(location, options);
      const char r = s.ok() ? 'r' : 'x';
      write_all(ready[1], &r, 1);
      char g;
      (void)read(gate[0], &g, 1);  // EOF when the parent opens the gate
      if (!s.ok()) _exit(2);
      Result<std::vector<std::int64_t>> v = fn(i, **s);
      if (!v.ok()) {
        const std::string msg = v.error().to_string() + "\n";
        write_all(STDERR_FILENO, msg.data(), msg.size());
        _exit(1);
      }
      const std::int64_t count = static_cast<std::int64_t>(v->size());
      write_all(res[1], &count, sizeof count);
      write_all(res[1], v->data(), v->size() * sizeof(std::int64_t));
      _exit(0);
    }
    close(res[1]);
    kids.push_back(pid);
    result_fds.push_back(res[0]);
  }
  close(ready[1]);
  close(gate[0]);
  int ready_count = 0;
  for (int i = 0; i < n; ++i) {
    char r = 0;
    if (!read_all(ready[0], &r, 1)) break;
    if (r == 'r') ++ready_count;
  }
  close(gate[1]);  // open the gate: every child runs now
  close(ready[0]);
  if (ready_count != n) out.error = "only " + std::to_string(ready_count) + " children opened";
  if (after_gate) after_gate();
  out.values.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    std::int64_t count = 0;
    if (read_all(result_fds[static_cast<std::size_t>(i)], &count, sizeof count) && count >= 0 &&
        count < 1'000'000) {
      auto& v = out.values[static_cast<std::size_t>(i)];
      v.resize(static_cast<std::size_t>(count));
      read_all(result_fds[static_cast<std::size_t>(i)], v.data(), v.size() * sizeof(std::int64_t));
    }
    close(result_fds[static_cast<std::size_t>(i)]);
  }
  for (pid_t pid : kids) {
    int status = 0;
    waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
      out.error +=
          " child " + std::to_string(pid) + " failed (status " + std::to_string(status) + ")";
  }
  return out;
}

std::vector<std::int64_t> make_users(Store& s, int n, const std::string& prefix) {
  std::vector<std::int64_t> ids;
  Status st = s.transaction([&]() -> Status {
    for (int i = 0; i < n; ++i) {
      auto u = s.users().create({.username = prefix + std::to_string(i)});
      if (!u.ok()) return u.error();
      ids.push_back(u->id);
    }
    return ok_status();
  });
  EXPECT_TRUE(st.ok()) << st.error().to_string();
  return ids;
}

StoreOptions patient() {
  StoreOptions o;
  o.sqlite.busy_timeout_ms = 120'000;
  o.pg.lock_timeout_ms = 120'000;
  return o;
}

class CrossProcessTest : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override { GL_REQUIRE_PG(GetParam()); }
  TestDb db_{GetParam(), "cross.db"};
};

TEST_P(CrossProcessTest, ProcessesBookingOneSlotOfCapacityKExactlyKWin) {
  const int kProcs = 8, kCapacity = 3;
  std::int64_t slot = 0;
  std::vector<std::int64_t> users;
  {
    auto s = db_.open();
    ASSERT_NE(s, nullptr);
    auto f = make_session(*s);
    auto created = s->schedule().create_slot({f.study_id, {}, 1000, 9000, kCapacity});
    ASSERT_TRUE(created.ok()) << created.error().to_string();
    slot = created->id;
    users = make_users(*s, kProcs, "booker");
  }
  auto r = run_children(
      db_.location(), kProcs,
      [&](int i, Store& s) -> Result<std::vector<std::int64_t>> {
        auto a = s.schedule().book_slot(slot, users[static_cast<std::size_t>(i)], 5);
        if (a.ok()) return std::vector<std::int64_t>{1};
        if (a.error().code == "conflict") return std::vector<std::int64_t>{0};
        return a.error();
      },
      patient());
  ASSERT_EQ(r.error, "");
  int won = 0;
  for (const auto& v : r.values) {
    ASSERT_EQ(v.size(), 1u);
    won += static_cast<int>(v[0]);
  }
  EXPECT_EQ(won, kCapacity);
  auto s = db_.open();
  EXPECT_EQ(s->schedule().get_slot(slot)->booked, kCapacity);
  EXPECT_EQ(s->schedule().appointments_of_slot(slot)->size(), static_cast<std::size_t>(kCapacity));
}

TEST_P(CrossProcessTest, ProcessesClaimingOneLinkExactlyOneWins) {
  const int kProcs = 8;
  {
    auto s = db_.open();
    ASSERT_NE(s, nullptr);
    auto f = make_session(*s);
    ASSERT_TRUE(s->schedule().create_link(f.study_id, "the-link", 1, {}).ok());
  }
  auto r = run_children(
      db_.location(), kProcs,
      [&](int, Store& s) -> Result<std::vector<std::int64_t>> {
        auto l = s.schedule().claim_link("the-link", std::nullopt, 10);
        if (l.ok()) return std::vector<std::int64_t>{1};
        if (l.error().code == "conflict") return std::vector<std::int64_t>{0};
        return l.error();
      },
      patient());
  ASSERT_EQ(r.error, "");
  int won = 0;
  for (const auto& v : r.values) won += static_cast<int>(v.at(0));
  EXPECT_EQ(won, 1);
}

TEST_P(CrossProcessTest, ResetTokenIsUsedOnceAcrossProcesses) {
  const int kProcs = 6;
  {
    auto s = db_.open();
    ASSERT_NE(s, nullptr);
    auto u = s->users().create({.username = "forgetful"});
    ASSERT_TRUE(u.ok());
    ASSERT_TRUE(s->auth().create_reset_token({"reset-hash", u->id, 0, 100000, std::nullopt}).ok());
  }
  auto r = run_children(
      db_.location(), kProcs,
      [&](int, Store& s) -> Result<std::vector<std::int64_t>> {
        auto used = s.auth().consume_reset_token("reset-hash", 50);
        if (used.ok()) return std::vector<std::int64_t>{1};
        if (used.error().code == "conflict") return std::vector<std::int64_t>{0};
        return used.error();
      },
      patient());
  ASSERT_EQ(r.error, "");
  int won = 0;
  for (const auto& v : r.values) won += static_cast<int>(v.at(0));
  EXPECT_EQ(won, 1);
}

TEST_P(CrossProcessTest, TwoServersHandingOutTheQueueNeverAssignAnEntryTwice) {
  const int kWaiting = 40, kServers = 2;
  std::int64_t study = 0, env_a = 0, env_b = 0;
  std::set<std::int64_t> joined;
  {
    auto s = db_.open();
    ASSERT_NE(s, nullptr);
    auto f = make_session(*s);
    study = f.study_id;
    env_a = f.environment_id;
    env_b = s->environments().create({"env b", "default", 7, 1000})->id;
    // Joined in shuffled user order: the hand-out order is the queue's.
    auto users = make_users(*s, kWaiting, "walkin");
    std::shuffle(users.begin(), users.end(), std::mt19937(17));
    for (std::int64_t u : users) {
      auto e = s->schedule().join_queue(study, u, 100);
      ASSERT_TRUE(e.ok()) << e.error().to_string();
      joined.insert(e->id);
    }
  }
  auto r = run_children(
      db_.location(), kServers,
      [&](int i, Store& s) -> Result<std::vector<std::int64_t>> {
        std::vector<std::int64_t> got;
        for (int k = 0; k < kWaiting + 1; ++k) {
          auto e = s.schedule().assign_next(study, i == 0 ? env_a : env_b, 200 + k);
          if (!e.ok()) {
            if (e.error().code == "not_found") break;
            return e.error();
          }
          got.push_back(e->id);
        }
        return got;
      },
      patient());
  ASSERT_EQ(r.error, "");
  std::multiset<std::int64_t> handed;
  for (const auto& v : r.values) {
    // Each server sees the entries it got in queue order.
    EXPECT_TRUE(std::is_sorted(v.begin(), v.end()));
    handed.insert(v.begin(), v.end());
  }
  EXPECT_EQ(handed.size(), static_cast<std::size_t>(kWaiting));
  EXPECT_EQ(std::set<std::int64_t>(handed.begin(), handed.end()), joined);
  auto s = db_.open();
  EXPECT_TRUE(s->schedule().waiting_entries(study)->empty());
}

TEST_P(CrossProcessTest, BalancedAssignmentAcrossProcessesDiffersByAtMostOne) {
  const int kProcs = 4, kPerProc = 25;
  std::int64_t study = 0;
  std::vector<std::int64_t> users;
  {
    auto s = db_.open();
    ASSERT_NE(s, nullptr);
    study = s->studies().create_study({.name = "paper"})->id;
    for (const char* n : {"none", "score", "full"})
      ASSERT_TRUE(s->studies().create_condition({study, n, FeedbackLevel::full, "default"}).ok());
    users = make_users(*s, kProcs * kPerProc, "participant");
    ASSERT_EQ(users.size(), static_cast<std::size_t>(kProcs * kPerProc));
  }
  auto r = run_children(
      db_.location(), kProcs,
      [&](int i, Store& s) -> Result<std::vector<std::int64_t>> {
        for (int k = 0; k < kPerProc; ++k) {
          auto a = s.studies().assign_condition_balanced(
              study, users[static_cast<std::size_t>(k * kProcs + i)], 1);
          if (!a.ok()) return a.error();
        }
        return std::vector<std::int64_t>{};
      },
      patient());
  ASSERT_EQ(r.error, "");
  auto s = db_.open();
  auto counts = s->studies().assignment_counts(study);
  ASSERT_TRUE(counts.ok());
  std::int64_t lo = 1 << 30, hi = 0, total = 0;
  for (auto [c, n] : *counts) {
    lo = std::min(lo, n);
    hi = std::max(hi, n);
    total += n;
  }
  EXPECT_EQ(total, kProcs * kPerProc);
  EXPECT_LE(hi - lo, 1);
}

TEST_P(CrossProcessTest, GraspAttemptIncrementsFromProcessesAllCount) {
  const int kProcs = 4, kPerProc = 25;
  std::int64_t grasp = 0;
  {
    auto s = db_.open();
    ASSERT_NE(s, nullptr);
    NewObjectModel m;
    m.label = "bowl";
    m.cloud.frame = "model";
    m.cloud.points.resize(10);
    auto model = s->models().create_model(m);
    ASSERT_TRUE(model.ok()) << model.error().to_string();
    NewModelGrasp g;
    g.model_id = model->summary.id;
    auto added = s->models().add_grasp(g);
    ASSERT_TRUE(added.ok()) << added.error().to_string();
    grasp = added->id;
  }
  auto r = run_children(
      db_.location(), kProcs,
      [&](int, Store& s) -> Result<std::vector<std::int64_t>> {
        for (int k = 0; k < kPerProc; ++k)
          if (auto g = s.models().record_grasp_attempt(grasp, k % 2 == 0); !g.ok())
            return g.error();
        return std::vector<std::int64_t>{};
      },
      patient());
  ASSERT_EQ(r.error, "");
  auto s = db_.open();
  auto grasps = s->models().list_grasps(s->models().list_models()->at(0).id);
  ASSERT_TRUE(grasps.ok());
  ASSERT_EQ(grasps->size(), 1u);
  EXPECT_EQ(grasps->at(0).attempts, kProcs * kPerProc);
  EXPECT_EQ(grasps->at(0).successes, kProcs * ((kPerProc + 1) / 2));
}

// A reader paging the event log by id while processes append must see
// every event: ids are handed out in commit order, so no id below the
// reader's cursor commits after the reader passed it.
TEST_P(CrossProcessTest, EventIdsIncreaseInAppendOrderAcrossProcesses) {
  const int kProcs = 4, kPerProc = 60;
  testing::SessionFixture f;
  {
    auto s = db_.open();
    ASSERT_NE(s, nullptr);
    f = make_session(*s);
  }
  std::atomic<bool> writers_done{false};
  std::vector<std::int64_t> seen;
  std::string reader_error;
  std::thread paging;
  // The reader opens and starts once the children are forked and racing.
  auto start_reader = [&] {
    paging = std::thread([&] {
      auto reader = db_.open();
      if (!reader) {
        reader_error = "reader could not open";
        return;
      }
      std::int64_t cursor = 0;
      for (;;) {
        const bool last_pass = writers_done.load();
        auto page = reader->events().list_study(f.study_id, cursor, 1000);
        if (!page.ok()) {
          reader_error = page.error().to_string();
          return;
        }
        for (const auto& e : *page) {
          seen.push_back(e.id);
          cursor = e.id;
        }
        if (last_pass && page->empty()) return;
        std::this_thread::yield();
      }
    });
  };
  auto r = run_children(
      db_.location(), kProcs,
      [&](int i, Store& s) -> Result<std::vector<std::int64_t>> {
        std::vector<std::int64_t> ids;
        for (int k = 0; k < kPerProc; ++k) {
          // Some appends inside a longer transaction, like DbWriter's batches.
          Result<std::int64_t> id = make_error("internal", "unset");
          Status st = s.transaction([&]() -> Status {
            id = s.events().append({f.session_id, k, "tick", "{\"p\":" + std::to_string(i) + "}"});
            if (!id.ok()) return id.error();
            if (k % 3 == 0) std::this_thread::yield();
            return ok_status();
          });
          if (!st.ok()) return st.error();
          ids.push_back(*id);
        }
        return ids;
      },
      patient(), start_reader);
  writers_done = true;
  paging.join();
  ASSERT_EQ(r.error, "");
  ASSERT_EQ(reader_error, "");
  std::set<std::int64_t> appended;
  for (const auto& v : r.values) {
    EXPECT_TRUE(std::is_sorted(v.begin(), v.end()));
    appended.insert(v.begin(), v.end());
  }
  EXPECT_EQ(appended.size(), static_cast<std::size_t>(kProcs * kPerProc));
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
  EXPECT_EQ(std::set<std::int64_t>(seen.begin(), seen.end()), appended)
      << "the reader missed events that committed after it paged past their ids";
}

// Nodes racing for one expired lease (processes started together): exactly
// one takes it, and its epoch is the only new one.
TEST_P(CrossProcessTest, ProcessesTakingOverOneExpiredLeaseExactlyOneWins) {
  const int kProcs = 8;
  std::int64_t env = 0;
  {
    auto s = db_.open();
    ASSERT_NE(s, nullptr);
    env = s->environments().create({"contended", "default", 5, 1000})->id;
    // held by a node that died: expired at 2000
    ASSERT_TRUE(s->leases().claim(env, "dead", "http://dead", "dead-1", 1000, 1000).ok());
  }
  auto r = run_children(
      db_.location(), kProcs,
      [&](int i, Store& s) -> Result<std::vector<std::int64_t>> {
        const std::string node = "node-" + std::to_string(i);
        auto l = s.leases().claim(env, node, "http://" + node, node + "-inst", 5000, 10'000);
        if (l.ok()) return std::vector<std::int64_t>{1, l->epoch, i};
        if (l.error().code == "conflict") return std::vector<std::int64_t>{0, 0, i};
        return l.error();
      },
      patient());
  ASSERT_EQ(r.error, "");
  int won = 0;
  std::int64_t winner = -1;
  for (const auto& v : r.values) {
    ASSERT_EQ(v.size(), 3u);
    if (v[0] == 1) {
      ++won;
      winner = v[2];
      EXPECT_EQ(v[1], 2);  // one takeover: epoch 1 -> 2
    }
  }
  EXPECT_EQ(won, 1);
  auto s = db_.open();
  auto all = s->leases().list();
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all->size(), 1u);
  EXPECT_EQ(all->front().node, "node-" + std::to_string(winner));
  EXPECT_EQ(all->front().epoch, 2);
}

INSTANTIATE_TEST_SUITE_P(, CrossProcessTest,
                         ::testing::Values(Backend::sqlite, Backend::postgresql),
                         testing::backend_name);

}  // namespace
}  // namespace grasplab::storage
