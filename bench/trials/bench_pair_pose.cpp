// bench_pair_pose: how often pairwise registration recovers the RIGHT POSE
// on simulator views, by the strict ground-truth test (core/pose_truth.hpp:
// within 1 cm at the target centroid and 10 degrees, up to each object's
// declared shape-and-colour symmetry; no on-surface fallback).
//
// Views: each object alone on the simulated table at fresh random resting
// poses (trials::TrialScenes: the head Kinect's noisy depth, the table-top
// segmentation), the same views the demonstration generator records. Every
// same-object pair is registered as Algorithm 1 registers a candidate edge
// (the view with more points is the base). Printed per object and in total:
// right poses, the median error of the right ones, the wrong ones by kind
// (turned ~180 degrees, slid with the turn right, other), and the CPU time
// per pair with cached features (thread CPU time, so other load on the
// machine does not count). Also per object and in total: the pairs whose
// views overlap at the true pose (at least half the target's points within
// delta of the base's once moved by the truth) and how many of those were
// right: two views of a mug from opposite sides share only the rim, and
// shape then prefers the unturned answer to the true one.
//
// usage: bench_pair_pose [--views N] [--set ten|29|files] [--object-file F.json]...
//                        [--seeds tuning|held-out] [--previous]
// [--all-icp-points]
//   --previous: without the half-turn test and the fine ICP (session 7's
//   additions; the yaw sweep's pivot on the axis of revolution stays), for a
//   before/after comparison in one build
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "bench_objects.hpp"
#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/trials/evaluation_seeds.hpp"
#include "grasplab/trials/object_sets.hpp"
#include "grasplab/trials/trial_scene.hpp"

using namespace grasplab;

namespace {

double thread_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

struct Tally {
  int pairs = 0, right = 0, failed = 0, turned = 0, slid = 0, other = 0;
  // pairs whose views overlap at the true pose (>= kOverlapping of the
  // target within delta of the base): the ones shape and colour can align
  int overlapping = 0, overlapping_right = 0;
  std::vector<double> rot_deg, trans_mm, cpu_ms;
  void add(const Tally& t) {
    pairs += t.pairs, right += t.right, failed += t.failed, turned += t.turned, slid += t.slid,
        other += t.other, overlapping += t.overlapping, overlapping_right += t.overlapping_right;
    rot_deg.insert(rot_deg.end(), t.rot_deg.begin(), t.rot_deg.end());
    trans_mm.insert(trans_mm.end(), t.trans_mm.begin(), t.trans_mm.end());
    cpu_ms.insert(cpu_ms.end(), t.cpu_ms.begin(), t.cpu_ms.end());
  }
};

constexpr double kOverlapping = 0.5;

void print_row(const std::string& name, const std::string& symmetry, const Tally& t) {
  std::printf("%-14s %-10s %5d %6.1f %% %7.2f %7.2f %5d %6d %4d %5d %6d %7.1f %5d %6.1f %%\n",
              name.c_str(), symmetry.c_str(), t.pairs, t.pairs ? 100.0 * t.right / t.pairs : 0.0,
              quantile(t.rot_deg, 0.5), quantile(t.trans_mm, 0.5), t.failed, t.turned, t.slid,
              t.other, t.pairs - t.right, quantile(t.cpu_ms, 0.5), t.overlapping,
              t.overlapping ? 100.0 * t.overlapping_right / t.overlapping : 0.0);
}

}  // namespace

int main(int argc, char** argv) {
  int views = 8;
  std::string set = "ten";
  bool set_given = false;
  std::vector<std::string> files;  // --object-file
  trials::SeedSet seeds = trials::SeedSet::kTuning;
  learning::BuildParams bp;
  for (int i = 1; i < argc; ++i) {
    const bool has = i + 1 < argc;
    if (!std::strcmp(argv[i], "--previous")) {
      // the registration before the half-turn test and the fine ICP
      bp.registration.test_half_turns = false;
      bp.registration.fine_icp_iterations = 0;
    } else if (!std::strcmp(argv[i], "--fine") && has) {
      // iterations,max distance (m) of the fine ICP
      std::sscanf(argv[++i], "%d,%lf", &bp.registration.fine_icp_iterations,
                  &bp.registration.fine_icp_max_distance);
    } else if (!std::strcmp(argv[i], "--no-half-turns")) {
      bp.registration.test_half_turns = false;
    } else if (!std::strcmp(argv[i], "--all-icp-points")) {
      // every point in every ICP iteration (before the point caps)
      bp.registration.icp_max_points = 0;
      bp.registration.fine_icp_max_points = 0;
    } else if (!std::strcmp(argv[i], "--views") && has) {
      views = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--set") && has) {
      set = argv[++i];
      set_given = true;
    } else if (!std::strcmp(argv[i], "--object-file") && has) {
      files.push_back(argv[++i]);
      if (set == "ten" && !set_given) set = "files";
    } else if (!std::strcmp(argv[i], "--seeds") && has) {
      auto s = trials::seed_set_from_string(argv[++i]);
      if (!s) {
        std::fprintf(stderr, "--seeds must be tuning or held-out\n");
        return 2;
      }
      seeds = *s;
    } else {
      std::fprintf(
          stderr,
          "usage: bench_pair_pose [--views N] [--set ten|29|files] [--object-file F.json]... "
          "[--seeds tuning|held-out] [--previous] [--all-icp-points]\n");
      return 2;
    }
  }
  if (views < 2 || views > 40) {
    std::fprintf(stderr, "--views must be 2 .. 40\n");
    return 2;
  }
  std::vector<sim::ObjectSpec> objects;
  if (!bench::bench_objects(set, files, objects)) return 2;
  trials::TrialScenes scenes(objects);
  const std::uint64_t base = trials::seed_base(seeds);
  std::printf("== pair poses: %zu objects x %d views, %s seeds (base %llu), strict truth test\n",
              objects.size(), views, to_string(seeds), static_cast<unsigned long long>(base));
  std::printf("%-14s %-10s %5s %8s %7s %7s %5s %6s %4s %5s %6s %7s %5s %8s\n", "object", "symmetry",
              "pairs", "right", "rot°", "mm", "fail", "turned", "slid", "other", "wrong", "cpu ms",
              "ovl", "ovl right");
  Tally all;
  std::vector<double> prepare_ms;
  for (std::size_t oi = 0; oi < objects.size(); ++oi) {
    const sim::ObjectSpec& spec = objects[oi];
    struct V {
      learning::PreparedCloud cloud;
      Eigen::Isometry3d pose;
    };
    std::vector<V> vs;
    for (int k = 0; k < views * 2 && static_cast<int>(vs.size()) < views; ++k) {
      auto placed = scenes.place(spec.name, base + oi * 1000 + static_cast<std::uint64_t>(k));
      if (!placed) continue;
      const double t0 = thread_ms();
      auto p = learning::prepare_cloud(placed->cloud, bp.prepare);
      prepare_ms.push_back(thread_ms() - t0);
      if (p) vs.push_back({std::move(*p), placed->object_to_base});
    }
    Tally t;
    for (std::size_t a = 0; a < vs.size(); ++a)
      for (std::size_t b = a + 1; b < vs.size(); ++b) {
        const V& bv = vs[a].cloud.size() >= vs[b].cloud.size() ? vs[a] : vs[b];
        const V& tv = &bv == &vs[a] ? vs[b] : vs[a];
        const double t0 = thread_ms();
        auto r = learning::register_clouds(bv.cloud, tv.cloud, bp.registration);
        t.cpu_ms.push_back(thread_ms() - t0);
        ++t.pairs;
        const bool overlapping =
            learning::compute_merge_metrics(bv.cloud, tv.cloud, bv.pose * tv.pose.inverse())
                .overlap >= kOverlapping;
        t.overlapping += overlapping;
        if (!r || !r->ok) {
          ++t.failed;
          continue;
        }
        const PoseError e = learning::merge_pose_error(tv.cloud, r->target_to_base, bv.pose,
                                                       tv.pose, spec.symmetry);
        if (e.within({})) {
          ++t.right;
          t.overlapping_right += overlapping;
          t.rot_deg.push_back(e.rotation * 180 / M_PI);
          t.trans_mm.push_back(e.translation * 1000);
        } else if (e.rotation > 2.6) {
          ++t.turned;
        } else if (e.rotation <= 0.1745) {
          ++t.slid;
        } else {
          ++t.other;
        }
      }
    print_row(spec.name, to_string(spec.symmetry.kind), t);
    all.add(t);
  }
  print_row("all", "", all);
  std::printf("\nright poses: %d / %d = %.1f %% (target >= 90 %%)\n", all.right, all.pairs,
              all.pairs ? 100.0 * all.right / all.pairs : 0.0);
  std::printf(
      "of the pairs whose views overlap at the true pose (>= %.0f %% of the target "
      "within delta): %d / %d = %.1f %%\n",
      100 * kOverlapping, all.overlapping_right, all.overlapping,
      all.overlapping ? 100.0 * all.overlapping_right / all.overlapping : 0.0);
  std::printf(
      "error of the right ones: median %.2f deg / %.2f mm, p90 %.2f deg / %.2f mm "
      "(target median <= 0.5 deg and 0.5 mm)\n",
      quantile(all.rot_deg, 0.5), quantile(all.trans_mm, 0.5), quantile(all.rot_deg, 0.9),
      quantile(all.trans_mm, 0.9));
  std::printf("cpu per pair (cached features): median %.1f ms, p90 %.1f ms, max %.1f ms\n",
              quantile(all.cpu_ms, 0.5), quantile(all.cpu_ms, 0.9), quantile(all.cpu_ms, 1.0));
  std::printf("prepare per view (once): median %.1f ms\n", quantile(prepare_ms, 0.5));
  return 0;
}
