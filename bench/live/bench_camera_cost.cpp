// bench_camera_cost [frames=200] [threads=1]: what one live camera frame
// costs the machine. Each thread owns a real Environment (the default scene:
// PR2, table, objects) and renders + JPEG-encodes its head camera (640x480,
// q75) `frames` times, as a live worker does for a subscriber. Prints wall
// fps and the process CPU milliseconds per frame, which — unlike wall time —
// barely moves when other programs share the cores. llvmpipe's rasteriser
// threads are included in the CPU figure (set LP_NUM_THREADS to compare).
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>
#include <vector>

#include "grasplab/sim/environment.hpp"

namespace {

double process_cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace grasplab;
  using Steady = std::chrono::steady_clock;
  const int frames = argc > 1 ? std::clamp(std::atoi(argv[1]), 1, 100000) : 200;
  const int threads = argc > 2 ? std::clamp(std::atoi(argv[2]), 1, 64) : 1;
  const char* lp = std::getenv("LP_NUM_THREADS");
  std::atomic<int> ready{0}, failed{0};
  std::atomic<bool> go{false};
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      sim::EnvironmentConfig cfg;
      cfg.seed = 1 + static_cast<std::uint64_t>(t);
      auto env = sim::Environment::create(cfg);
      // first frame creates this thread's OSMesa context and uploads meshes
      if (!env || !(*env)->render_jpeg(sim::CameraId::kHead, 75)) ++failed;
      ++ready;
      while (!go) std::this_thread::yield();
      if (failed) return;
      for (int i = 0; i < frames; ++i)
        if (!(*env)->render_jpeg(sim::CameraId::kHead, 75)) {
          ++failed;
          return;
        }
    });
  while (ready < threads) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const double cpu0 = process_cpu_seconds();
  const auto t0 = Steady::now();
  go = true;
  for (std::thread& th : pool) th.join();
  const double wall = std::chrono::duration<double>(Steady::now() - t0).count();
  const double cpu = process_cpu_seconds() - cpu0;
  if (failed) {
    std::fprintf(stderr, "rendering failed\n");
    return 1;
  }
  const double n = static_cast<double>(frames) * threads;
  std::printf("head camera 640x480 q75, %d thread(s) x %d frames, LP_NUM_THREADS=%s\n", threads,
              frames, lp ? lp : "(default)");
  std::printf("wall fps %.1f   CPU ms per frame %.2f   (wall %.2f s, CPU %.2f s)\n", n / wall,
              1e3 * cpu / n, wall, cpu);
  return 0;
}
