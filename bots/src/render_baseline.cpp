#include "grasplab/bots/render_baseline.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "grasplab/sim/environment.hpp"

namespace grasplab::bots {

double bare_render_encode_fps(int threads, double seconds, int quality) {
  threads = std::clamp(threads, 1, 64);
  seconds = std::clamp(seconds, 0.2, 60.0);
  using Steady = std::chrono::steady_clock;
  std::atomic<int> ready{0};
  std::atomic<bool> go{false}, failed{false};
  std::atomic<std::uint64_t> frames{0};
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      sim::EnvironmentConfig cfg;
      cfg.seed = 1 + static_cast<std::uint64_t>(t);
      auto env = sim::Environment::create(cfg);
      // the renderer is created on first use on this thread
      if (!env || !(*env)->render_jpeg(sim::CameraId::kHead, quality)) failed = true;
      ++ready;
      for (int i = 0; i < 60'000 && !go; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      if (failed) return;
      const auto until = Steady::now() + std::chrono::duration_cast<Steady::duration>(
                                             std::chrono::duration<double>(seconds));
      for (int i = 0; i < 1'000'000 && Steady::now() < until; ++i) {
        if (!(*env)->render_jpeg(sim::CameraId::kHead, quality)) return;
        ++frames;
      }
    });
  for (int i = 0; i < 120'000 && ready < threads; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const auto t0 = Steady::now();
  go = true;
  for (std::thread& th : pool) th.join();
  const double dt = std::chrono::duration<double>(Steady::now() - t0).count();
  if (failed || dt <= 0) return 0;
  return static_cast<double>(frames) / std::max(dt, seconds);
}

}  // namespace grasplab::bots
