// bench_storage: figures for the database (SPEC §8 style; prints, never
// fails). Demonstrations written per second through DbWriter with a
// realistic payload (~3 000-point cloud, ~40 kB JPEG, pressure arrays,
// ground truth) for both sync modes and several batch sizes; read queries
// per second for "list sessions of a study" with N reader threads.
//   bench_storage [--demos N] [--seconds S] [--dir PATH]
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "grasplab/storage/db_writer.hpp"
#include "grasplab/storage/sqlite_store.hpp"

using namespace grasplab;
using namespace grasplab::storage;
using Clock = std::chrono::steady_clock;

namespace {

NewDemonstration demo(std::int64_t session, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(-0.08f, 0.08f);
  NewDemonstration x;
  x.session_id = session;
  x.time_ms = 1'700'000'000'000 + seed;
  x.label = "bowl";
  x.gripper_pose.position = {0.6, 0.0, 0.8};
  x.gripper_pose.orientation = {0.7071067811865476, 0, 0.7071067811865476, 0};
  x.left_finger = {5, 3, std::vector<float>(15, 0.5f)};
  x.right_finger = {5, 3, std::vector<float>(15, 0.4f)};
  x.cloud.points.resize(3000);
  for (auto& p : x.cloud.points) {
    p.x = 0.7f + d(rng);
    p.y = d(rng);
    p.z = 0.78f + d(rng);
    p.r = static_cast<std::uint8_t>(rng());
    p.g = static_cast<std::uint8_t>(rng());
    p.b = static_cast<std::uint8_t>(rng());
  }
  x.head_image_jpeg.resize(40'000);
  for (auto& b : x.head_image_jpeg) b = static_cast<std::uint8_t>(rng());
  x.head_image_jpeg[0] = 0xff;
  x.head_image_jpeg[1] = 0xd8;
  x.head_image_jpeg[2] = 0xff;
  x.ground_truth = GroundTruth{"obj0", "bowl", {}};
  return x;
}

struct Fixture {
  std::int64_t study = 0, session = 0;
};

Fixture setup(Store& s, int sessions) {
  Fixture f;
  auto u = s.users().create({.username = "bench_user"});
  f.study = s.studies().create_study({.name = "bench"})->id;
  auto c = s.studies().create_condition({f.study, "full", FeedbackLevel::full, "default"});
  auto e = s.environments().create({"bench env", "default", 1, 0});
  Status st = s.transaction([&]() -> Status {
    for (int i = 0; i < sessions; ++i) {
      auto r = s.sessions().start({u->id, f.study, c->id, e->id, {}, {}, i});
      if (!r.ok()) return r.error();
      f.session = r->id;
    }
    return ok_status();
  });
  if (!st.ok()) std::fprintf(stderr, "setup: %s\n", st.error().to_string().c_str());
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  int demos = 400;
  double seconds = 2.0;
  std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("grasplab_bench_" + std::to_string(getpid()));
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--demos")) demos = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--seconds")) seconds = std::atof(argv[i + 1]);
    if (!std::strcmp(argv[i], "--dir")) dir = argv[i + 1];
  }
  std::filesystem::create_directories(dir);

  std::printf(
      "bench_storage: SQLite (WAL), demonstrations of 3000 points + 40 kB JPEG, %d per run\n\n",
      demos);
  std::printf("%-8s %-7s %-10s %12s %12s %10s\n", "sync", "batch", "in-flight", "demos/s", "MB/s",
              "ms/demo");
  // payloads built once; encoding of the cloud still happens per write
  std::vector<NewDemonstration> payload;
  for (int i = 0; i < 16; ++i) payload.push_back(demo(0, static_cast<std::uint32_t>(i)));
  const double bytes_per_demo = 3000 * 15 + 40'000 + 2 * (12 + 60);
  for (SyncMode sync : {SyncMode::full, SyncMode::normal}) {
    for (auto [batch, inflight] : {std::pair<int, int>{1, 1}, {64, 1}, {64, 16}, {64, 64}}) {
      const auto path = (dir / ("w_" + std::to_string(static_cast<int>(sync)) + "_" +
                                std::to_string(batch) + "_" + std::to_string(inflight) + ".db"))
                            .string();
      auto store = open_sqlite_store(path, {.sync = sync});
      if (!store.ok()) {
        std::fprintf(stderr, "%s\n", store.error().to_string().c_str());
        return 1;
      }
      Fixture f = setup(**store, 1);
      DbWriter w(std::move(store).value(),
                 {.queue_capacity = 1024, .max_batch = static_cast<std::size_t>(batch)});
      std::deque<std::future<Result<std::int64_t>>> pending;
      int failed = 0;
      const auto t0 = Clock::now();
      for (int i = 0; i < demos; ++i) {
        NewDemonstration d = payload[i % payload.size()];
        d.session_id = f.session;
        pending.push_back(w.submit_demonstration(std::move(d)));
        while (static_cast<int>(pending.size()) >= inflight) {
          if (!pending.front().get().ok()) ++failed;
          pending.pop_front();
        }
      }
      while (!pending.empty()) {
        if (!pending.front().get().ok()) ++failed;
        pending.pop_front();
      }
      const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
      std::printf("%-8s %-7d %-10d %12.1f %12.2f %10.3f%s\n",
                  sync == SyncMode::full ? "FULL" : "NORMAL", batch, inflight, demos / dt,
                  demos * bytes_per_demo / dt / 1e6, 1000.0 * dt / demos,
                  failed ? " (failures!)" : "");
    }
  }

  // readers: list sessions of a study (100 rows of 2000), N threads, own connections
  std::printf(
      "\nlist sessions of a study (100 of 2000 rows per query), one connection per thread\n");
  std::printf("%-8s %14s %14s\n", "threads", "queries/s", "us/query");
  const auto rpath = (dir / "read.db").string();
  std::int64_t study = 0;
  {
    auto s = open_sqlite_store(rpath);
    if (!s.ok()) return 1;
    study = setup(**s, 2000).study;
  }
  for (int threads : {1, 2, 4, 8}) {
    std::atomic<std::int64_t> queries{0};
    std::atomic<bool> stop{false};
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t)
      pool.emplace_back([&, t] {
        auto s = open_sqlite_store(rpath);
        if (!s.ok()) return;
        std::int64_t after = t * 100;
        while (!stop) {
          auto page = (*s)->sessions().list_by_study(study, after % 1900, 100);
          if (page.ok() && page->size() == 100) ++queries;
          after += 37;
        }
      });
    const auto t0 = Clock::now();
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    stop = true;
    for (auto& th : pool) th.join();
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    std::printf("%-8d %14.0f %14.1f\n", threads, queries / dt, 1e6 * dt * threads / queries);
  }
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  return 0;
}
