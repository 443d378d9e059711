// Child process of the SIGKILL durability test: writes demonstrations
// through DbWriter forever and prints "ACK <id> <seed>" on stdout for each
// one whose future reported success (i.e. after COMMIT). The parent kills
// it with SIGKILL at a random moment.
//   storage_durability_child <db> <session_id> <first_seed>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <string>

#include "grasplab/storage/db_writer.hpp"
#include "grasplab/storage/sqlite_durability.hpp"
#include "storage_test_util.hpp"

using namespace grasplab::storage;

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s <db> <session_id> <first_seed>\n", argv[0]);
    return 2;
  }
  const std::string path = argv[1];
  const std::int64_t session = std::atoll(argv[2]);
  std::uint32_t seed = static_cast<std::uint32_t>(std::atoll(argv[3]));
  auto store = open_sqlite_store(path, {.busy_timeout_ms = 30'000});
  if (!store.ok()) {
    std::fprintf(stderr, "open: %s\n", store.error().to_string().c_str());
    return 3;
  }
  // what the writer's connection really does at COMMIT (the parent checks it:
  // a SIGKILL cannot show a missing fsync)
  auto mode = sqlite_sync_mode(**store);
  if (!mode.ok()) {
    std::fprintf(stderr, "sync mode: %s\n", mode.error().to_string().c_str());
    return 3;
  }
  {
    const char* line = *mode == SyncMode::full ? "SYNC full\n" : "SYNC normal\n";
    if (write(1, line, std::strlen(line)) < 0) return 5;
  }
  DbWriter writer(std::move(store).value(), {.queue_capacity = 64, .max_batch = 16});
  std::deque<std::pair<std::uint32_t, std::future<grasplab::Result<std::int64_t>>>> inflight;
  for (;;) {
    while (inflight.size() < 8) {
      const std::uint32_t s = seed++;
      inflight.emplace_back(s, writer.submit_demonstration(
                                   grasplab::storage::testing::make_demo(session, s, 1500, 8000)));
    }
    auto [s, fut] = std::move(inflight.front());
    inflight.pop_front();
    auto r = fut.get();
    if (!r.ok()) {
      std::fprintf(stderr, "write failed: %s\n", r.error().to_string().c_str());
      return 4;
    }
    char line[64];
    const int n = std::snprintf(line, sizeof line, "ACK %lld %u\n", static_cast<long long>(*r), s);
    if (write(1, line, static_cast<std::size_t>(n)) != n) return 5;
  }
}
