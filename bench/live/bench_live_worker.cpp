// bench_live_worker [seconds=5] [S...=1 2]: S environment workers in real
// time, each with a reader of its head camera at 30 fps; a head step command
// every 0.5 s. Prints delivered fps per session, command -> first frame
// showing the change (p50/p95/p99 ms) and the process RSS. Transport not
// included (no WebSocket): the worker side of SPEC §8's live benchmark.
#include <unistd.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <thread>
#include <vector>

#include "grasplab/live/binary_frames.hpp"
#include "grasplab/live/environment_worker.hpp"

using namespace grasplab;
using namespace grasplab::live;
using Steady = std::chrono::steady_clock;

namespace {

double rss_mb() {
  std::ifstream f("/proc/self/statm");
  long pages = 0, resident = 0;
  f >> pages >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / 1e6;
}

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 5.0;
  std::vector<int> counts;
  for (int i = 2; i < argc; ++i) counts.push_back(std::atoi(argv[i]));
  if (counts.empty()) counts = {1, 2};
  std::printf("S  fps/session(min..max)  cmd->frame p50/p95/p99 ms  RSS MB\n");
  for (int s_count : counts) {
    std::vector<std::unique_ptr<EnvironmentWorker>> workers;
    for (int s = 0; s < s_count; ++s) {
      WorkerOptions o;
      o.environment.seed = 1 + static_cast<std::uint64_t>(s);
      auto w = EnvironmentWorker::start(o);
      if (!w) {
        std::fprintf(stderr, "worker: %s\n", w.error().to_string().c_str());
        return 1;
      }
      SessionInfo info;
      info.feedback = FeedbackLevel::score;
      (*w)->begin_session(info);
      (*w)->subscribe(sim::CameraId::kHead, 30, 75);
      workers.push_back(std::move(*w));
    }
    std::mutex m;
    std::vector<double> latencies;
    std::vector<std::uint64_t> delivered(s_count, 0);
    std::atomic<bool> done{false};
    std::vector<std::thread> threads;
    for (int s = 0; s < s_count; ++s) {
      threads.emplace_back([&, s] {
        EnvironmentWorker& w = *workers[s];
        std::uint32_t seen = 0;
        int step = 1;
        auto next_cmd = Steady::now() + std::chrono::milliseconds(500);
        std::uint64_t wait_version = 0;
        Steady::time_point sent{};
        while (!done) {
          const auto now = Steady::now();
          if (wait_version == 0 && now >= next_cmd) {
            Command c;
            c.type = CommandType::kHead;
            c.pan_steps = step;
            step = -step;
            wait_version = w.snapshot().scene_version + 1;
            sent = now;
            (void)w.submit(c, nullptr);
            next_cmd = now + std::chrono::milliseconds(500);
          }
          PublishedFrame f = w.latest_frame(sim::CameraId::kHead);
          if (f.bytes && f.sequence != seen) {
            seen = f.sequence;
            ++delivered[s];
            Result<FrameHeader> h = decode_frame_header(*f.bytes);
            if (h && wait_version && h->scene_version >= wait_version) {
              std::lock_guard lock(m);
              latencies.push_back(
                  std::chrono::duration<double, std::milli>(Steady::now() - sent).count());
              wait_version = 0;
            }
          }
          std::this_thread::sleep_for(std::chrono::milliseconds(2));
        }
      });
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    done = true;
    for (std::thread& t : threads) t.join();
    double lo = 1e9, hi = 0;
    for (std::uint64_t d : delivered) {
      lo = std::min(lo, static_cast<double>(d) / seconds);
      hi = std::max(hi, static_cast<double>(d) / seconds);
    }
    std::printf("%-2d %6.1f..%-6.1f           %6.1f / %6.1f / %6.1f     %7.1f\n", s_count, lo, hi,
                pct(latencies, 0.5), pct(latencies, 0.95), pct(latencies, 0.99), rss_mb());
    std::fflush(stdout);
  }
  return 0;
}
