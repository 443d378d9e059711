// The SIGKILL durability test (SPEC §4): a child process writes
// demonstrations through DbWriter and prints each acknowledged id; the
// parent kills it with SIGKILL at random moments, 20 rounds, and checks
// after each that the file passes PRAGMA integrity_check and holds every
// acknowledged demonstration, intact.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <sstream>

#include "storage_test_util.hpp"

extern char** environ;

namespace grasplab::storage {
namespace {

using testing::make_demo;
using testing::make_session;
using testing::open_or_die;
using testing::TempDir;

struct Round {
  std::map<std::int64_t, std::uint32_t> acked;  // id -> seed
  bool exited_early = false;
  std::string sync;  // the writer connection's PRAGMA synchronous ("full" / "normal")
};

// Runs the child for kill_after_ms, SIGKILLs it, returns what it acknowledged.
Round run_child(const std::string& db, std::int64_t session, std::uint32_t first_seed,
                int kill_after_ms) {
  Round round;
  int fds[2];
  if (pipe(fds) != 0) return round;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
  posix_spawn_file_actions_addclose(&fa, fds[0]);
  const std::string exe = GRASPLAB_DURABILITY_CHILD;
  const std::string session_s = std::to_string(session), seed_s = std::to_string(first_seed);
  char* argv[] = {const_cast<char*>(exe.c_str()), const_cast<char*>(db.c_str()),
                  const_cast<char*>(session_s.c_str()), const_cast<char*>(seed_s.c_str()), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, exe.c_str(), &fa, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  close(fds[1]);
  if (rc != 0) {
    close(fds[0]);
    ADD_FAILURE() << "cannot start " << exe;
    return round;
  }
  std::string buffer;
  auto read_some = [&](int timeout_ms) -> bool {  // false at EOF
    pollfd p{fds[0], POLLIN, 0};
    if (poll(&p, 1, timeout_ms) <= 0) return true;
    char chunk[4096];
    const ssize_t n = read(fds[0], chunk, sizeof chunk);
    if (n <= 0) return false;
    buffer.append(chunk, static_cast<std::size_t>(n));
    return true;
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(kill_after_ms);
  while (std::chrono::steady_clock::now() < deadline) {
    if (!read_some(5)) {
      round.exited_early = true;
      break;
    }
  }
  kill(pid, SIGKILL);
  // Whatever the child wrote before it died is still in the pipe.
  while (read_some(1000)) {
  }
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  std::istringstream lines(buffer);
  std::string line;
  while (std::getline(lines, line)) {
    std::istringstream l(line);
    std::string tag;
    std::int64_t id = 0;
    std::uint32_t seed = 0;
    // A torn last line (killed mid-write) has no newline and is skipped.
    if (line.rfind("SYNC ", 0) == 0 && lines.good()) round.sync = line.substr(5);
    if (l >> tag >> id >> seed && tag == "ACK" && lines.good()) round.acked[id] = seed;
  }
  return round;
}

TEST(DurabilityTest, SigkillNeverLosesAnAcknowledgedDemonstration) {
  TempDir dir;
  const std::string db = dir.file("durable.db");
  std::int64_t session = 0;
  {
    auto s = open_or_die(db);
    ASSERT_NE(s, nullptr);
    session = make_session(*s).session_id;
  }
  std::mt19937 rng(20161);
  std::uniform_int_distribution<int> when(40, 400);
  std::map<std::int64_t, std::uint32_t> all_acked;
  std::uint32_t seed = 1;
  int sync_reported = 0;
  for (int round = 0; round < 20; ++round) {
    SCOPED_TRACE("round " + std::to_string(round));
    Round r = run_child(db, session, seed, when(rng));
    EXPECT_FALSE(r.exited_early) << "the child stopped on its own (see its stderr)";
    // every acknowledged commit was fsynced: the page cache survives a
    // SIGKILL, so only the mode itself shows a missing fsync. A kill that
    // lands before the child reported its mode (a slow start, e.g. under
    // ASan) leaves it empty; every mode reported must be full
    if (!r.sync.empty()) {
      EXPECT_EQ(r.sync, "full");
      ++sync_reported;
    }
    seed += 100'000;
    all_acked.insert(r.acked.begin(), r.acked.end());

    auto s = open_or_die(db);
    ASSERT_NE(s, nullptr);
    ASSERT_EQ(s->integrity_check().value(), "ok");
    for (const auto& [id, demo_seed] : all_acked) {
      auto d = s->demonstrations().get(id);
      ASSERT_TRUE(d.ok()) << "acknowledged demonstration " << id
                          << " is missing: " << d.error().to_string();
      ASSERT_EQ(*d->summary.label, "object_" + std::to_string(demo_seed));
      const NewDemonstration expect = make_demo(session, demo_seed, 1500, 8000);
      ASSERT_EQ(d->cloud.points.size(), expect.cloud.points.size());
      EXPECT_EQ(d->cloud.points.back().x, expect.cloud.points.back().x);
      EXPECT_EQ(d->head_image_jpeg, expect.head_image_jpeg);
      EXPECT_TRUE(s->demonstrations().ground_truth(id).ok());
    }
  }
  // The sqlite3 shell agrees, when installed (deploy/install-deps.sh installs it).
  if (std::system("command -v sqlite3 >/dev/null 2>&1") == 0) {
    FILE* p = popen(("sqlite3 '" + db + "' 'PRAGMA integrity_check'").c_str(), "r");
    ASSERT_NE(p, nullptr);
    char out[256] = {};
    const std::size_t n = fread(out, 1, sizeof out - 1, p);
    pclose(p);
    EXPECT_EQ(std::string(out, n), "ok\n");
  }
  // The test means something only if the child got work acknowledged, and
  // reported its synchronous mode in most rounds.
  EXPECT_GT(all_acked.size(), 20u);
  EXPECT_GE(sync_reported, 10) << "rounds whose child reported its synchronous mode";
  std::printf("durability: %zu acknowledged demonstrations survived 20 SIGKILLs\n",
              all_acked.size());
}

}  // namespace
}  // namespace grasplab::storage
