// Figures of the simulator-backed learning pipeline (SPEC §8):
//   - ms per simulated grasp trial, by stage (place, segment, recognise,
//     execute), for model grasps through recognition and for ground-truth grasps
//   - model construction time for the 10-object set from simulated views
//   - recognition ms per query at 10 / 30 / 100 models (real sim views)
// usage: bench_trials [--views N] [--trials N]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <set>
#include <string>
#include <vector>

#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/recognition.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/trials/object_sets.hpp"
#include "grasplab/trials/sim_grasp_tester.hpp"

using namespace grasplab;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void print_stats(const char* what, const trials::TesterStats& s) {
  if (s.trials == 0) return;
  std::printf(
      "%-34s %4d trials  %6.0f ms/trial  (place %.0f, segment %.0f, recognise %.0f, "
      "execute %.0f)  success %d, recognised %d\n",
      what, s.trials, s.mean_ms(), s.place_ms / s.trials, s.segment_ms / s.trials,
      s.recognise_ms / s.trials, s.execute_ms / s.trials, s.succeeded, s.recognised);
}

}  // namespace

int main(int argc, char** argv) {
  int views = 4, trials_n = 10;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--views")) views = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--trials")) trials_n = std::atoi(argv[i + 1]);
  }
  if (views < 1 || views > 50 || trials_n < 1 || trials_n > 1000) {
    std::fprintf(stderr, "usage: bench_trials [--views 1..50] [--trials 1..1000]\n");
    return 2;
  }
  const auto objects = trials::ten_objects();
  trials::SimGraspTester tester(objects);

  // simulated views of the 10 objects (first placement also builds each scene)
  std::vector<learning::View> all;
  double t0 = now_s();
  double seg_ms = 0;
  int n_seg = 0;
  for (const auto& o : objects)
    for (int v = 0; v < views; ++v) {
      auto p = tester.scenes().place(o.name, 100 + v);
      if (!p) continue;
      auto env = tester.scenes().environment(o.name);
      learning::View view;
      view.id = static_cast<std::int64_t>(all.size()) + 1;
      view.label = o.label;
      view.cloud = p->cloud;
      if (auto plan = sim::top_down_grasp_for(**env, o.name)) view.grasps = {plan->grasp};
      all.push_back(std::move(view));
      if (v > 0) seg_ms += p->segment_ms, ++n_seg;
    }
  std::printf("views: %zu of 10 objects in %.1f s (segmentation %.0f ms per view)\n", all.size(),
              now_s() - t0, n_seg ? seg_ms / n_seg : 0.0);

  // model construction for the 10-object set
  learning::BuildStats bs;
  t0 = now_s();
  auto models = learning::build_models(all, learning::threshold_decision(), {}, &bs);
  if (!models) {
    std::fprintf(stderr, "build failed: %s\n", models.error().to_string().c_str());
    return 1;
  }
  std::printf(
      "model construction, 10 objects x %d views: %.2f s, %zu models, %d registrations "
      "(%.0f ms each), %d merges\n",
      views, now_s() - t0, models->size(), bs.registrations,
      bs.registrations ? 1000 * bs.seconds / bs.registrations : 0.0, bs.merges);

  // one model per label first (the largest), then the rest
  std::stable_sort(models->begin(), models->end(), [](const auto& a, const auto& b) {
    return a.member_views.size() > b.member_views.size();
  });
  {
    std::vector<learning::ObjectModel> first, rest;
    std::set<std::string> seen;
    for (auto& m : *models) (seen.insert(m.label).second ? first : rest).push_back(std::move(m));
    first.insert(first.end(), std::make_move_iterator(rest.begin()),
                 std::make_move_iterator(rest.end()));
    *models = std::move(first);
  }
  // recognition ms per query against 10 / 30 / 100 models (fresh sim views)
  std::vector<std::pair<std::string, PointCloud>> queries;
  for (int k = 0; k < 10; ++k) {
    const auto& o = objects[static_cast<std::size_t>(k) % objects.size()];
    if (auto p = tester.scenes().place(o.name, 900 + k)) queries.emplace_back(o.label, p->cloud);
  }
  for (std::size_t n : {10u, 30u, 100u}) {
    learning::Recognizer rec;
    for (std::size_t i = 0; i < n; ++i) {
      learning::ObjectModel m = (*models)[i % models->size()];
      m.id = static_cast<std::int64_t>(i) + 1;
      if (i >= models->size()) {
        // more models: the same shapes recoloured, so the index has to sort them out
        for (auto& pt : m.cloud.points) pt.r = static_cast<std::uint8_t>((pt.r + 37 * i) % 256);
        m.prepared = {};
        m.label += "_" + std::to_string(i);
      }
      (void)rec.add_model(std::move(m));
    }
    int correct = 0;
    const double tr = now_s();
    for (const auto& [label, cloud] : queries) {
      auto r = rec.recognise(cloud);
      if (r && r->label == label) ++correct;
    }
    std::printf("recognition at %3zu models: %.0f ms per query, %d/%zu correct\n", n,
                1000 * (now_s() - tr) / std::max<std::size_t>(1, queries.size()), correct,
                queries.size());
  }

  // ms per simulated grasp trial
  tester.reset_stats();
  for (int t = 0; t < trials_n; ++t) {
    const learning::ObjectModel& m = (*models)[static_cast<std::size_t>(t) % models->size()];
    if (m.grasps.empty()) continue;
    (void)tester.try_grasp(m, m.grasps[0], 5000 + t);
  }
  print_stats("model grasp trials (recognition)", tester.stats());
  tester.reset_stats();
  for (int t = 0; t < trials_n; ++t) {
    const auto& o = objects[static_cast<std::size_t>(t) % objects.size()];
    auto placed = tester.scenes().place(o.name, 1);
    auto env = tester.scenes().environment(o.name);
    auto plan = sim::top_down_grasp_for(**env, o.name);
    if (!placed || !plan) continue;
    tester.reset_stats();
    (void)tester.run_object_trial(o.name, placed->object_to_base.inverse() * plan->grasp, 7000 + t);
    static trials::TesterStats sum;
    const auto& s = tester.stats();
    sum.trials += s.trials, sum.succeeded += s.succeeded, sum.recognised += s.recognised;
    sum.total_ms += s.total_ms, sum.place_ms += s.place_ms, sum.segment_ms += s.segment_ms;
    sum.execute_ms += s.execute_ms;
    if (t == trials_n - 1) print_stats("ground-truth top-down trials", sum);
  }
  return 0;
}
