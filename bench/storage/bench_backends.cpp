// bench_backends: SQLite and PostgreSQL side by side in one run (prints,
// never fails): demonstrations committed per second through DbWriter with
// 1 and 16 in flight (SQLite synchronous=FULL; PostgreSQL fsync=on,
// synchronous_commit=on: both acknowledge only what is on disk), "list 100
// sessions of a study" per second, and booking contention (8 connections
// booking slots of capacity 4; the counts are checked).
//   bench_backends [--demos N] [--seconds S] [--pg URL]
// Without --pg it starts a throwaway PostgreSQL 15 cluster (fsync on) in a
// temporary directory, like the storage tests.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "../../tests/storage/pg_test_cluster.hpp"
#include "grasplab/storage/db_writer.hpp"
#include "grasplab/storage/pg_store.hpp"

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
  std::int64_t study = 0, session = 0, user = 0;
};

Fixture setup(Store& s, int sessions) {
  Fixture f;
  auto u = s.users().create({.username = "bench_user"});
  f.user = u->id;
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

// A fresh database of the backend: a new SQLite file or a new PG database.
struct Backend {
  std::string name;
  std::function<std::string()> fresh;
};

double demos_per_second(const std::string& location, int demos, int inflight,
                        const std::vector<NewDemonstration>& payload, int* failed) {
  StoreOptions o;
  o.sqlite.sync = SyncMode::full;
  auto store = open_store(location, o);
  if (!store.ok()) {
    std::fprintf(stderr, "%s\n", store.error().to_string().c_str());
    return 0;
  }
  Fixture f = setup(**store, 1);
  DbWriter w(std::move(store).value(), {.queue_capacity = 1024, .max_batch = 64});
  std::deque<std::future<Result<std::int64_t>>> pending;
  const auto t0 = Clock::now();
  for (int i = 0; i < demos; ++i) {
    NewDemonstration d = payload[static_cast<std::size_t>(i) % payload.size()];
    d.session_id = f.session;
    pending.push_back(w.submit_demonstration(std::move(d)));
    while (static_cast<int>(pending.size()) >= inflight) {
      if (!pending.front().get().ok()) ++*failed;
      pending.pop_front();
    }
  }
  while (!pending.empty()) {
    if (!pending.front().get().ok()) ++*failed;
    pending.pop_front();
  }
  return demos / std::chrono::duration<double>(Clock::now() - t0).count();
}

double list_per_second(const std::string& location, int threads, double seconds) {
  std::int64_t study = 0;
  {
    auto s = open_store(location);
    if (!s.ok()) return 0;
    study = setup(**s, 2000).study;
  }
  std::atomic<std::int64_t> queries{0};
  std::atomic<bool> stop{false};
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      auto s = open_store(location);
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
  return queries / std::chrono::duration<double>(Clock::now() - t0).count();
}

// 8 connections book every one of 100 slots of capacity 4 (8 bookers per
// slot, so half lose); returns bookings/s, *exact = every slot has 4.
double booking_per_second(const std::string& location, bool* exact) {
  const int kThreads = 8, kSlots = 100, kCapacity = 4;
  std::vector<std::int64_t> slots, users;
  {
    auto s = open_store(location);
    if (!s.ok()) return 0;
    Fixture f = setup(**s, 1);
    for (int i = 0; i < kSlots; ++i)
      slots.push_back(
          (*s)->schedule().create_slot({f.study, {}, 1000 + i * 10, 1005 + i * 10, kCapacity})->id);
    for (int t = 0; t < kThreads; ++t)
      users.push_back((*s)->users().create({.username = "booker" + std::to_string(t)})->id);
  }
  std::atomic<int> won{0}, errors{0};
  std::vector<std::thread> pool;
  const auto t0 = Clock::now();
  for (int t = 0; t < kThreads; ++t)
    pool.emplace_back([&, t] {
      StoreOptions o;
      o.sqlite.busy_timeout_ms = 60'000;
      o.pg.lock_timeout_ms = 60'000;
      auto s = open_store(location, o);
      if (!s.ok()) return;
      for (std::int64_t slot : slots) {
        auto r = (*s)->schedule().book_slot(slot, users[static_cast<std::size_t>(t)], 1);
        if (r.ok())
          ++won;
        else if (r.error().code != "conflict")
          ++errors;
      }
    });
  for (auto& th : pool) th.join();
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  *exact = won == kSlots * kCapacity && errors == 0;
  return kThreads * kSlots / dt;
}

}  // namespace

int main(int argc, char** argv) {
  int demos = 300;
  double seconds = 2.0;
  std::string pg_url;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--demos")) demos = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--seconds")) seconds = std::atof(argv[i + 1]);
    if (!std::strcmp(argv[i], "--pg")) pg_url = argv[i + 1];
  }
  const auto dir =
      std::filesystem::temp_directory_path() / ("grasplab_bench_be_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  int n_sqlite = 0;
  Backend sqlite{"sqlite", [&] {
                   return "sqlite:" + (dir / ("b" + std::to_string(n_sqlite++) + ".db")).string();
                 }};
  int n_pg = 0;
  grasplab::storage::testing::set_pg_cluster_fsync(true);
  Backend pg{"postgresql", [&]() -> std::string {
               if (!pg_url.empty()) {
                 // An existing server: the URL's database, used as is (must be empty).
                 std::string err;
                 if (n_pg++ > 0)
                   grasplab::storage::testing::pg_exec(
                       pg_url, "DROP SCHEMA public CASCADE; CREATE SCHEMA public", &err);
                 return pg_url;
               }
               std::string err;
               std::string url = grasplab::storage::testing::new_pg_database(&err);
               if (url.empty()) std::fprintf(stderr, "postgresql: %s\n", err.c_str());
               return url;
             }};
  if (!pg_url.empty())
    std::fprintf(stderr, "note: --pg reuses one database; later runs drop its schema first\n");

  std::vector<NewDemonstration> payload;
  for (int i = 0; i < 16; ++i) payload.push_back(demo(0, static_cast<std::uint32_t>(i)));
  std::printf(
      "bench_backends: demonstrations of 3000 points + 40 kB JPEG through DbWriter (batch 64), "
      "%d per run; commits on disk (SQLite FULL, PostgreSQL fsync on)\n\n",
      demos);
  std::printf("%-30s %14s %14s %8s\n", "figure", "sqlite", "postgresql", "pg/sqlite");
  auto row = [](const char* name, double a, double b, const char* note) {
    std::printf("%-30s %14.1f %14.1f %8.2f%s\n", name, a, b, a > 0 ? b / a : 0.0, note);
    std::fflush(stdout);
  };
  for (int inflight : {1, 16}) {
    int fa = 0, fb = 0;
    const double a = demos_per_second(sqlite.fresh(), demos, inflight, payload, &fa);
    const std::string url = pg.fresh();
    const double b = url.empty() ? 0 : demos_per_second(url, demos, inflight, payload, &fb);
    const std::string name = "demos committed/s, " + std::to_string(inflight) + " in flight";
    row(name.c_str(), a, b, fa || fb ? "  (failures!)" : "");
  }
  for (int threads : {1, 4}) {
    const double a = list_per_second(sqlite.fresh(), threads, seconds);
    const std::string url = pg.fresh();
    const double b = url.empty() ? 0 : list_per_second(url, threads, seconds);
    const std::string name = "list 100 sessions/s, " + std::to_string(threads) + " thr";
    row(name.c_str(), a, b, "");
  }
  {
    bool ea = false, eb = false;
    const double a = booking_per_second(sqlite.fresh(), &ea);
    const std::string url = pg.fresh();
    const double b = url.empty() ? 0 : booking_per_second(url, &eb);
    row("booking attempts/s, 8 conns", a, b,
        ea && eb ? "  (exactly 4 per slot on both)" : "  (COUNTS WRONG!)");
  }
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  // The cluster of new_pg_database is stopped by the test environment's
  // TearDown, which a bench never runs; stop it here.
  grasplab::storage::testing::stop_pg_cluster();
  return 0;
}
