// bench_registration: figures for SPEC §8 "registration" (printed, never
// pass/fail): ms per pair per stage with cached features at ~1000 points,
// model construction time for a 10-object synthetic set (~10 views each),
// ms per recognition query for 10, 30 and 100 models.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/recognition.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/learning/synthetic.hpp"

#include "bench_util.hpp"

using namespace grasplab;
using namespace grasplab::learning;
using bench::Clock;
using bench::ms;

namespace {

double median(const std::vector<double>& v) {
  return bench::quantile(v, 0.5);
}
double pct(const std::vector<double>& v, double q) {
  return bench::quantile(v, q);
}

View view_of(const SyntheticObject& o, std::int64_t id, const ViewParams& vp, std::mt19937_64& rng,
             double yaw) {
  Eigen::Isometry3d p = random_table_pose(o, vp, rng);
  p.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  View v;
  v.id = id;
  v.label = o.name;
  v.cloud = render_view(o, p, vp, rng).cloud;
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.translation() = p * Eigen::Vector3d(0, 0, 0.05);
  v.grasps = {g};
  return v;
}

}  // namespace

int main() {
  const auto objects = default_objects();
  std::mt19937_64 rng(2026);

  // 1. pairwise registration per stage at ~1000 points (3 mm views, 3.5 mm voxels)
  {
    ViewParams vp;
    vp.spacing = 0.003;
    PrepareParams pp;
    pp.voxel_size = 0.0035;
    std::vector<double> prep, match, ransac, icp, metrics, total;
    std::vector<double> pts;
    int good = 0, pairs = 0;
    for (int k = 0; k < 40; ++k) {
      const auto& o = objects[static_cast<std::size_t>(k) % objects.size()];
      const Eigen::Isometry3d pb = random_table_pose(o, vp, rng);
      std::uniform_real_distribution<double> dyaw(-0.8, 0.8);
      Eigen::Isometry3d pt = pb;
      pt.linear() =
          Eigen::AngleAxisd(dyaw(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix() * pb.linear();
      pt.translation() += Eigen::Vector3d(0.05, -0.03, 0);
      const auto vb = render_view(o, pb, vp, rng);
      const auto vt = render_view(o, pt, vp, rng);
      auto t0 = Clock::now();
      auto b = prepare_cloud(vb.cloud, pp);
      auto t = prepare_cloud(vt.cloud, pp);
      auto t1 = Clock::now();
      if (!b.ok() || !t.ok()) continue;
      prep.push_back(ms(t0, t1) / 2);
      pts.push_back(static_cast<double>(b->size()));
      auto r = register_clouds(*b, *t);
      auto t2 = Clock::now();
      const MergeMetrics m = compute_merge_metrics(*b, *t, r->target_to_base);
      auto t3 = Clock::now();
      (void)m;
      match.push_back(r->ms_matching);
      ransac.push_back(r->ms_ransac);
      icp.push_back(r->ms_icp);
      metrics.push_back(ms(t2, t3));
      total.push_back(ms(t1, t3));
      ++pairs;
      if (merge_matches_truth(*t, r->target_to_base, pb, pt, o.symmetry)) ++good;
    }
    std::printf(
        "== pairwise registration (%d pairs, median %.0f points after filtering, yaw +-46 deg)\n",
        pairs, median(pts));
    std::printf("%-28s %10s %10s\n", "stage", "median ms", "p90 ms");
    std::printf("%-28s %10.2f %10.2f\n", "prepare (per cloud, once)", median(prep), pct(prep, 0.9));
    std::printf("%-28s %10.2f %10.2f\n", "descriptor matching", median(match), pct(match, 0.9));
    std::printf("%-28s %10.2f %10.2f\n", "RANSAC (4-DOF [+6-DOF])", median(ransac),
                pct(ransac, 0.9));
    std::printf("%-28s %10.2f %10.2f\n", "ICP point-to-plane", median(icp), pct(icp, 0.9));
    std::printf("%-28s %10.2f %10.2f\n", "merge metrics", median(metrics), pct(metrics, 0.9));
    std::printf("%-28s %10.2f %10.2f   (target <= 100 ms median)\n", "pair total (cached features)",
                median(total), pct(total, 0.9));
    std::printf(
        "correct vs ground truth (strict: 1 cm / 10 deg up to declared symmetry): %d / %d\n\n",
        good, pairs);
  }

  // 2. model construction, 10 objects x 10 views
  {
    ViewParams vp;
    vp.spacing = 0.006;
    std::vector<View> views;
    std::int64_t id = 1;
    for (const auto& o : objects)
      for (int k = 0; k < 10; ++k) views.push_back(view_of(o, id++, vp, rng, 0.63 * k));
    BuildStats st;
    auto t0 = Clock::now();
    auto models = build_models(views, threshold_decision(), BuildParams{}, &st);
    auto t1 = Clock::now();
    std::size_t n = models.ok() ? models->size() : 0;
    std::printf("== model construction (10 objects x 10 views, per label)\n");
    std::printf("%-28s %10.1f\n", "total seconds", ms(t0, t1) / 1000);
    std::printf("%-28s %10d\n", "registrations", st.registrations);
    std::printf("%-28s %10.2f\n", "ms per registration+metrics",
                ms(t0, t1) / std::max(1, st.registrations));
    std::printf("%-28s %10d\n", "merges", st.merges);
    std::printf("%-28s %10zu\n\n", "models", n);
  }

  // 3. recognition query time vs number of models
  {
    ViewParams vp;
    vp.spacing = 0.006;
    std::printf("== recognition (models from 6 views each; queries are fresh views)\n");
    std::printf("%8s %12s %12s %12s %10s\n", "models", "median ms", "p90 ms", "candidates",
                "accuracy");
    for (std::size_t count : {10u, 30u, 100u}) {
      const auto set = object_set(count, 11);
      Recognizer rec;
      std::int64_t id = 1;
      for (const auto& o : set) {
        std::vector<View> views;
        for (int k = 0; k < 6; ++k) views.push_back(view_of(o, id++, vp, rng, 1.05 * k));
        auto models = build_models(views, threshold_decision());
        if (!models.ok()) continue;
        for (auto& m : *models) (void)rec.add_model(std::move(m));
      }
      std::vector<double> t;
      double cand = 0;
      int right = 0, total = 0;
      for (int q = 0; q < 30; ++q) {
        const auto& o = set[static_cast<std::size_t>(q) % set.size()];
        const auto v = random_view(o, vp, rng);
        auto t0 = Clock::now();
        auto r = rec.recognise(v.cloud);
        auto t1 = Clock::now();
        if (!r.ok()) continue;
        t.push_back(ms(t0, t1));
        cand += static_cast<double>(r->candidates);
        ++total;
        if (r->label == o.name) ++right;
      }
      std::printf("%8zu %12.1f %12.1f %12.1f %9.1f%%\n", rec.size(), median(t), pct(t, 0.9),
                  cand / std::max(1, total), 100.0 * right / std::max(1, total));
    }
    std::printf("(target <= 100 ms per query at 30 models; 'models' counts graph components)\n");
  }
  return 0;
}
