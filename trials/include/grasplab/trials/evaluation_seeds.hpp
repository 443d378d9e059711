// Two disjoint sets of seeds for the simulated evaluations.
//
//   tuning    what physics, grasp profiles and learning parameters may be
//             tuned against: the tests, the default benchmark runs and any
//             run made while changing the code use these.
//   held-out  the documented headline figures come from these, run once per
//             release of the figures (docs/learning-evaluation.md); nothing
//             is tuned against them.
//
// A seed set is a base; runs derive every scene, pose and profile seed from
// base + offset with offsets below kSeedSetSpan, so the two sets never share
// a seed.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace grasplab::trials {

enum class SeedSet { kTuning, kHeldOut };

inline constexpr std::uint64_t kSeedSetSpan = 1'000'000;

inline std::uint64_t seed_base(SeedSet s) {
  return s == SeedSet::kTuning ? 1 : 7 * kSeedSetSpan + 1;
}

inline const char* to_string(SeedSet s) {
  return s == SeedSet::kTuning ? "tuning" : "held-out";
}

// "tuning" | "held-out" (also "heldout"); nullopt otherwise.
inline std::optional<SeedSet> seed_set_from_string(const std::string& s) {
  if (s == "tuning") return SeedSet::kTuning;
  if (s == "held-out" || s == "heldout") return SeedSet::kHeldOut;
  return std::nullopt;
}

}  // namespace grasplab::trials
