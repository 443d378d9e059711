// Timing and order statistics the learning benchmarks print.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <vector>

namespace grasplab::bench {

using Clock = std::chrono::steady_clock;

// Milliseconds from a to b.
inline double ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// The q-quantile (0..1) of v by nearest rank; 0 when v is empty.
inline double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

}  // namespace grasplab::bench
