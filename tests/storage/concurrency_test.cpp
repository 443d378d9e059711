// Atomic storage operations under concurrency: balanced assignment, slot
// booking (threads and forked processes on one file), one-time links.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <thread>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::make_session;
using testing::open_or_die;
using testing::TempDir;

constexpr SqliteOptions kPatient{.busy_timeout_ms = 60'000};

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

TEST(ConcurrencyTest, BalancedAssignmentAcrossThreadsDiffersByAtMostOne) {
  TempDir dir;
  const std::string path = dir.file("assign.db");
  auto setup = open_or_die(path);
  ASSERT_NE(setup, nullptr);
  auto study = setup->studies().create_study({.name = "paper"});
  for (auto [n, l] :
       {std::pair{"none", FeedbackLevel::none}, std::pair{"score", FeedbackLevel::score},
        std::pair{"full", FeedbackLevel::full}})
    ASSERT_TRUE(setup->studies().create_condition({study->id, n, l, "default"}).ok());
  const int kUsers = 301;
  auto users = make_users(*setup, kUsers, "participant");
  ASSERT_EQ(static_cast<int>(users.size()), kUsers);

  // 6 threads, each with its own connection, assign interleaved users.
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  for (int t = 0; t < 6; ++t)
    threads.emplace_back([&, t] {
      auto s = open_sqlite_store(path, kPatient);
      if (!s.ok()) {
        ++failures;
        return;
      }
      for (int i = t; i < kUsers; i += 6)
        if (!(*s)->studies().assign_condition_balanced(study->id, users[i], 1).ok()) ++failures;
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  auto counts = setup->studies().assignment_counts(study->id);
  ASSERT_TRUE(counts.ok());
  ASSERT_EQ(counts->size(), 3u);
  std::int64_t lo = kUsers, hi = 0, total = 0;
  for (auto [cond, n] : *counts) {
    lo = std::min(lo, n);
    hi = std::max(hi, n);
    total += n;
  }
  EXPECT_EQ(total, kUsers);
  EXPECT_LE(hi - lo, 1);
  // Re-assigning is idempotent.
  auto again = setup->studies().assign_condition_balanced(study->id, users[0], 2);
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->newly_assigned);
  EXPECT_EQ(again->condition_id,
            setup->studies().get_assignment(study->id, users[0])->condition_id);
}

TEST(ConcurrencyTest, BookingRaceAcrossThreadsHasExactlyOneWinnerPerSlot) {
  TempDir dir;
  const std::string path = dir.file("book.db");
  auto setup = open_or_die(path);
  ASSERT_NE(setup, nullptr);
  auto f = make_session(*setup);
  const int kSlots = 10, kThreads = 8;
  std::vector<std::int64_t> slots;
  for (int i = 0; i < kSlots; ++i)
    slots.push_back(
        setup->schedule().create_slot({f.study_id, {}, 1000 + i * 2000, 2000 + i * 2000, 1})->id);
  auto users = make_users(*setup, kThreads, "booker");

  std::atomic<int> wins{0}, conflicts{0}, other{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      auto s = open_sqlite_store(path, kPatient);
      if (!s.ok()) {
        ++other;
        return;
      }
      for (std::int64_t slot : slots) {
        auto r = (*s)->schedule().book_slot(slot, users[t], 5);
        if (r.ok())
          ++wins;
        else if (r.error().code == "conflict")
          ++conflicts;
        else
          ++other;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(wins.load(), kSlots);
  EXPECT_EQ(conflicts.load(), kSlots * (kThreads - 1));
  EXPECT_EQ(other.load(), 0);
  for (std::int64_t slot : slots)
    EXPECT_EQ(setup->schedule().appointments_of_slot(slot)->size(), 1u);
}

TEST(ConcurrencyTest, BookingRaceAcrossProcessesHasExactlyOneWinnerPerSlot) {
  TempDir dir;
  const std::string path = dir.file("fork.db");
  std::vector<std::int64_t> slots, users;
  const int kProcs = 6, kSlots = 12;
  {
    auto setup = open_or_die(path);
    ASSERT_NE(setup, nullptr);
    auto f = make_session(*setup);
    for (int i = 0; i < kSlots; ++i)
      slots.push_back(
          setup->schedule().create_slot({f.study_id, {}, 1000 + i * 2000, 2000 + i * 2000, 1})->id);
    users = make_users(*setup, kProcs, "proc");
  }  // no connection is open across fork()

  std::vector<pid_t> kids;
  for (int p = 0; p < kProcs; ++p) {
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      // Child: its own connection; exit code = number of slots won.
      int won = 0;
      auto s = open_sqlite_store(path, kPatient);
      if (!s.ok()) _exit(200);
      for (std::int64_t slot : slots) {
        auto r = (*s)->schedule().book_slot(slot, users[p], 5);
        if (r.ok())
          ++won;
        else if (r.error().code != "conflict")
          _exit(201);
      }
      s->reset();
      _exit(won);
    }
    kids.push_back(pid);
  }
  int total_won = 0;
  for (pid_t pid : kids) {
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status));
    ASSERT_LT(WEXITSTATUS(status), 200) << "child failed with " << WEXITSTATUS(status);
    total_won += WEXITSTATUS(status);
  }
  EXPECT_EQ(total_won, kSlots);
  auto check = open_or_die(path);
  for (std::int64_t slot : slots) EXPECT_EQ(check->schedule().get_slot(slot)->booked, 1);
  EXPECT_EQ(check->integrity_check().value(), "ok");
}

TEST(ConcurrencyTest, OneTimeLinkIsClaimedExactlyOnce) {
  TempDir dir;
  const std::string path = dir.file("links.db");
  auto setup = open_or_die(path);
  ASSERT_NE(setup, nullptr);
  auto f = make_session(*setup);
  const int kLinks = 20, kThreads = 6;
  for (int i = 0; i < kLinks; ++i)
    ASSERT_TRUE(setup->schedule().create_link(f.study_id, "tok" + std::to_string(i), 1, {}).ok());
  std::atomic<int> wins{0}, conflicts{0}, other{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&] {
      auto s = open_sqlite_store(path, kPatient);
      if (!s.ok()) {
        ++other;
        return;
      }
      for (int i = 0; i < kLinks; ++i) {
        auto r = (*s)->schedule().claim_link("tok" + std::to_string(i), std::nullopt, 10);
        if (r.ok())
          ++wins;
        else if (r.error().code == "conflict")
          ++conflicts;
        else
          ++other;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(wins.load(), kLinks);
  EXPECT_EQ(conflicts.load(), kLinks * (kThreads - 1));
  EXPECT_EQ(other.load(), 0);
  auto links = setup->schedule().list_links(f.study_id);
  ASSERT_TRUE(links.ok());
  for (const auto& l : *links) EXPECT_TRUE(l.used_at_ms);
}

TEST(ConcurrencyTest, OneStoreSharedByThreadsSerialisesCalls) {
  TempDir dir;
  auto s = open_or_die(dir.file("shared.db"));
  ASSERT_NE(s, nullptr);
  auto f = make_session(*s);
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&] {
      for (int i = 0; i < 50; ++i) {
        if (!s->events().append({f.session_id, i, "tick", "{}"}).ok()) ++failures;
        if (!s->sessions().get(f.session_id).ok()) ++failures;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(s->events().list_session(f.session_id, 0, 1000)->size(), 200u);
}

}  // namespace
}  // namespace grasplab::storage
