#include "grasplab/trials/merge_pairs.hpp"

#include <algorithm>
#include <atomic>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/object_sets.hpp"

namespace grasplab::trials {
namespace {

struct Candidate {
  std::size_t base = 0, target = 0;
  PairKind kind = PairKind::kSameLabel;
};

// Size and colour attributes of an object (means over its views) for the
// similarity ranking: principal extents in metres, mean colour 0..255.
struct Look {
  Eigen::Vector3d extent = Eigen::Vector3d::Zero();
  Eigen::Vector3d colour = Eigen::Vector3d::Zero();
  int n = 0;
};

// Distance of two looks: 1 per centimetre of extent difference (L2 over the
// three principal extents) plus 1 per 25 colour levels.
double look_distance(const Look& a, const Look& b) {
  return (a.extent - b.extent).norm() / 0.01 + (a.colour - b.colour).norm() / 25.0;
}

}  // namespace

const char* to_string(PairKind k) {
  return k == PairKind::kSameLabel ? "same label" : "similar object";
}

std::string PairSetSummary::to_string() const {
  std::ostringstream o;
  o << same_label + similar_object << " pairs: " << same_label << " same-label ("
    << same_label_correct << " correct by ground truth, " << same_label - same_label_correct
    << " wrong, of which " << mislabelled << " mislabelled views of two objects), "
    << similar_object << " of different but similar objects (all wrong)";
  return o.str();
}

Result<std::vector<GroundTruthView>> load_ground_truth_views(
    storage::Store& store, const learning::LoadFilter& filter,
    const std::vector<sim::ObjectSpec>& objects) {
  auto loaded = learning::load_demonstrations(store, filter);
  if (!loaded) return loaded.error();
  std::vector<GroundTruthView> out;
  for (learning::TruthView& t : loaded->with_truth) {
    const auto own = std::find_if(objects.begin(), objects.end(),
                                  [&](const sim::ObjectSpec& o) { return o.name == t.object; });
    t.symmetry = own != objects.end() ? own->symmetry : symmetry_of(t.object);
    out.push_back(std::move(t));
  }
  return out;
}

Result<std::vector<TruthPair>> label_merge_pairs(const std::vector<GroundTruthView>& views,
                                                 const MergePairSetParams& p,
                                                 PairSetSummary* summary,
                                                 const PairProgress& progress) {
  if (p.similar_objects < 1 || p.similar_objects > 20)
    return make_error("invalid_argument", "similar objects must be 1 .. 20", "similar_objects");
  if (p.threads < 1 || p.threads > 16)
    return make_error("invalid_argument", "threads must be 1 .. 16", "threads");
  // prepare every view once (features are cached in PreparedCloud)
  std::vector<learning::PreparedCloud> prepared(views.size());
  std::vector<std::size_t> usable;
  for (std::size_t i = 0; i < views.size(); ++i) {
    auto pc = learning::prepare_cloud(views[i].view.cloud, p.build.prepare);
    if (!pc) continue;
    prepared[i] = std::move(pc.value());
    usable.push_back(i);
  }
  // the base of a pair is the view with more points, as in Algorithm 1
  auto ordered = [&](std::size_t a, std::size_t b, PairKind k) {
    return prepared[a].size() >= prepared[b].size() ? Candidate{a, b, k} : Candidate{b, a, k};
  };
  std::mt19937_64 rng(p.seed);
  std::vector<Candidate> same;
  for (std::size_t x = 0; x < usable.size(); ++x)
    for (std::size_t y = x + 1; y < usable.size(); ++y)
      if (views[usable[x]].view.label == views[usable[y]].view.label)
        same.push_back(ordered(usable[x], usable[y], PairKind::kSameLabel));
  std::shuffle(same.begin(), same.end(), rng);
  if (same.size() > p.max_same_label) same.resize(p.max_same_label);

  // objects that look alike: nearest by size and colour
  std::map<std::string, Look> looks;
  for (std::size_t i : usable) {
    Look& l = looks[views[i].object];
    l.extent += prepared[i].extent_sorted();
    l.colour += prepared[i].colour_mean();
    ++l.n;
  }
  for (auto& [name, l] : looks) {
    l.extent /= l.n;
    l.colour /= l.n;
  }
  std::set<std::pair<std::string, std::string>> similar;  // unordered object pairs
  for (const auto& [a, la] : looks) {
    std::vector<std::pair<double, std::string>> near;
    for (const auto& [b, lb] : looks)
      if (b != a) near.push_back({look_distance(la, lb), b});
    std::sort(near.begin(), near.end());
    for (std::size_t k = 0; k < near.size() && k < static_cast<std::size_t>(p.similar_objects); ++k)
      similar.insert(std::minmax(a, near[k].second));
  }
  std::vector<Candidate> cross;
  for (std::size_t x = 0; x < usable.size(); ++x)
    for (std::size_t y = x + 1; y < usable.size(); ++y) {
      const std::string& oa = views[usable[x]].object;
      const std::string& ob = views[usable[y]].object;
      if (oa != ob && similar.count(std::minmax(oa, ob)))
        cross.push_back(ordered(usable[x], usable[y], PairKind::kSimilarObject));
    }
  std::shuffle(cross.begin(), cross.end(), rng);
  if (cross.size() > p.max_similar_object) cross.resize(p.max_similar_object);

  std::vector<Candidate> all = same;
  all.insert(all.end(), cross.begin(), cross.end());
  std::vector<TruthPair> out(all.size());
  std::vector<std::string> errors(all.size());
  std::atomic<std::size_t> next{0};
  std::mutex mu;
  int done = 0;
  auto worker = [&]() {
    for (std::size_t k = next++; k < all.size(); k = next++) {
      const Candidate& c = all[k];
      const GroundTruthView& b = views[c.base];
      const GroundTruthView& t = views[c.target];
      TruthPair& tp = out[k];
      tp.base_view = b.view.id;
      tp.target_view = t.view.id;
      tp.base_object = b.object;
      tp.target_object = t.object;
      tp.kind = c.kind;
      auto reg =
          learning::register_clouds(prepared[c.base], prepared[c.target], p.build.registration);
      if (!reg) {
        errors[k] = reg.error().to_string();
        continue;
      }
      tp.registration_ok = reg->ok;
      tp.target_to_base = reg->target_to_base;
      tp.metrics = learning::compute_merge_metrics(prepared[c.base], prepared[c.target],
                                                   reg->target_to_base, p.build.delta);
      // the true target -> base transform exists only for one object
      if (b.object == t.object) {
        tp.error = learning::merge_pose_error(prepared[c.target], reg->target_to_base,
                                              b.object_to_base, t.object_to_base, t.symmetry);
        tp.correct = reg->ok && tp.error->within(p.tolerance);
      }
      std::lock_guard<std::mutex> lock(mu);
      ++done;
      if (progress) progress(done, static_cast<int>(all.size()));
    }
  };
  const int n = std::max(1, std::min<int>(p.threads, static_cast<int>(all.size())));
  std::vector<std::thread> pool;
  for (int i = 0; i < n; ++i) pool.emplace_back(worker);
  for (std::thread& th : pool) th.join();
  for (const std::string& e : errors)
    if (!e.empty()) return make_error("registration_failed", e, "views");
  if (summary) {
    *summary = {};
    for (const TruthPair& tp : out) {
      if (tp.kind == PairKind::kSameLabel) {
        ++summary->same_label;
        summary->same_label_correct += tp.correct;
        summary->mislabelled += tp.base_object != tp.target_object;
      } else {
        ++summary->similar_object;
      }
    }
  }
  return out;
}

PairPoseSummary summarise_pair_poses(const std::vector<TruthPair>& pairs,
                                     const std::vector<GroundTruthView>& views,
                                     const PoseTolerance& tolerance) {
  std::map<std::string, ObjectSymmetry> symmetry;
  for (const GroundTruthView& v : views) symmetry[v.object] = v.symmetry;
  PairPoseSummary s;
  for (const TruthPair& tp : pairs) {
    if (tp.kind != PairKind::kSameLabel || tp.base_object != tp.target_object) continue;
    PairPoseRow& r = s.per_object[tp.base_object];
    r.object = tp.base_object;
    r.symmetry = symmetry[tp.base_object];
    ++r.pairs;
    ++s.pairs;
    if (!tp.registration_ok || !tp.error) {
      ++r.failed;
    } else if (tp.error->within(tolerance)) {
      ++r.right;
      ++s.right;
      r.rotation_deg.push_back(tp.error->rotation * 180 / 3.14159265358979323846);
      r.translation_mm.push_back(tp.error->translation * 1000);
    } else if (tp.error->rotation > 2.6) {
      ++r.turned;  // within 31 degrees of a half-turn
    } else if (tp.error->rotation <= tolerance.max_rotation) {
      ++r.slid;  // the turn is right, the position is not
    } else {
      ++r.other;
    }
  }
  return s;
}

std::string pair_pose_table(const PairPoseSummary& s) {
  auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(1);
  o << "Every same-object pair registered as Algorithm 1 registers an edge; right = the object "
       "pose the registration implies within the tolerance of the truth, up to the object's "
       "declared symmetry (no on-surface fallback). Wrong ones: *turned* = off by more than "
       "150°, *slid* = the turn right but the position not.\n\n"
    << "| object | symmetry | pairs | right | median error of the right ones | failed | turned "
       "| slid | other |\n|---|---|---|---|---|---|---|---|---|\n";
  std::vector<double> all_r, all_t;
  for (const auto& [name, r] : s.per_object) {
    o << "| " << name << " | " << to_string(r.symmetry.kind) << " | " << r.pairs << " | "
      << (r.pairs ? 100.0 * r.right / r.pairs : 0.0) << " % | ";
    o.precision(2);
    o << median(r.rotation_deg) << "° / " << median(r.translation_mm) << " mm";
    o.precision(1);
    o << " | " << r.failed << " | " << r.turned << " | " << r.slid << " | " << r.other << " |\n";
    all_r.insert(all_r.end(), r.rotation_deg.begin(), r.rotation_deg.end());
    all_t.insert(all_t.end(), r.translation_mm.begin(), r.translation_mm.end());
  }
  o << "| **all** | | " << s.pairs << " | **" << 100 * s.right_share() << " %** | ";
  o.precision(2);
  o << median(all_r) << "° / " << median(all_t) << " mm | | | | |\n";
  return o.str();
}

}  // namespace grasplab::trials
