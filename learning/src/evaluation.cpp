// Evaluations and the Markdown/SVG report.
#include "grasplab/learning/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

namespace grasplab::learning {
namespace {

std::string pct(double v) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(1);
  o << 100 * v << " %";
  return o.str();
}

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else if (c == '"')
      o += "&quot;";
    else
      o += c;
  }
  return o;
}

Status check(const RecognitionEvalParams& p) {
  if (p.iterations < 1 || p.iterations > 100)
    return make_error("invalid_argument", "iterations must be in [1, 100]", "iterations");
  if (!(p.train_fraction > 0 && p.train_fraction < 1))
    return make_error("invalid_argument", "train_fraction must be in (0, 1)", "train_fraction");
  return ok_status();
}

std::map<std::string, std::vector<const View*>> by_label(const std::vector<View>& views) {
  std::map<std::string, std::vector<const View*>> m;
  for (const auto& v : views) m[v.label].push_back(&v);
  return m;
}

// Trains on `train`, recognises `test`; returns accuracy and fills confusion.
Result<double> train_and_test(const std::vector<View>& train, const std::vector<View>& test,
                              const MergeDecision& decide, const RecognitionEvalParams& p,
                              ConfusionMatrix* cm) {
  auto built = build_models(train, decide, p.build);
  if (!built.ok()) return built.error();
  // views that merge with nothing else of their label stay out (mislabels)
  SplitModels models = split_outlier_models(std::move(built.value()));
  Recognizer rec(p.recognition);
  for (auto& m : models.kept)
    if (auto s = rec.add_model(std::move(m)); !s) return s.error();
  int right = 0, total = 0;
  for (const auto& v : test) {
    auto r = rec.recognise(v.cloud);
    const std::string pred = r.ok() ? r->label : "unknown";
    cm->add(v.label, pred);
    ++total;
    if (pred == v.label) ++right;
  }
  return total > 0 ? static_cast<double>(right) / total : 0.0;
}

ConfusionMatrix empty_matrix(const std::vector<View>& views) {
  ConfusionMatrix m;
  std::set<std::string> labels;
  for (const auto& v : views) labels.insert(v.label);
  m.labels.assign(labels.begin(), labels.end());
  m.counts.assign(m.labels.size(), std::vector<int>(m.labels.size() + 1, 0));
  return m;
}

}  // namespace

void ConfusionMatrix::add(const std::string& actual, const std::string& predicted) {
  auto a = std::find(labels.begin(), labels.end(), actual);
  if (a == labels.end()) return;
  auto p = std::find(labels.begin(), labels.end(), predicted);
  const auto col = p == labels.end() ? labels.size() : static_cast<std::size_t>(p - labels.begin());
  ++counts[static_cast<std::size_t>(a - labels.begin())][col];
}
int ConfusionMatrix::total() const {
  int t = 0;
  for (const auto& r : counts)
    for (int c : r) t += c;
  return t;
}
double ConfusionMatrix::accuracy() const {
  int d = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) d += counts[i][i];
  return total() > 0 ? static_cast<double>(d) / total() : 0;
}

Result<SubsamplingResult> evaluate_recognition_subsampling(const std::vector<View>& views,
                                                           const MergeDecision& decide,
                                                           const RecognitionEvalParams& p) {
  if (auto s = check(p); !s) return s.error();
  const auto groups = by_label(views);
  for (const auto& [l, g] : groups)
    if (g.size() < 2)
      return make_error("invalid_argument", "label '" + l + "' needs at least 2 views", "views");
  SubsamplingResult res;
  res.confusion = empty_matrix(views);
  std::mt19937_64 rng(p.seed);
  for (int it = 0; it < p.iterations; ++it) {
    std::vector<View> train, test;
    for (const auto& [l, g] : groups) {
      std::vector<const View*> s = g;
      std::shuffle(s.begin(), s.end(), rng);
      const auto n = std::clamp<std::size_t>(
          static_cast<std::size_t>(std::lround(p.train_fraction * static_cast<double>(s.size()))),
          1, s.size() - 1);
      for (std::size_t i = 0; i < s.size(); ++i) (i < n ? train : test).push_back(*s[i]);
    }
    auto acc = train_and_test(train, test, decide, p, &res.confusion);
    if (!acc.ok()) return acc.error();
    res.accuracies.push_back(*acc);
  }
  for (double a : res.accuracies) res.mean += a;
  res.mean /= static_cast<double>(res.accuracies.size());
  if (res.accuracies.size() > 1) {
    double s = 0;
    for (double a : res.accuracies) s += (a - res.mean) * (a - res.mean);
    res.sd = std::sqrt(s / static_cast<double>(res.accuracies.size() - 1));
  }
  return res;
}

Result<HoldoutResult> evaluate_holdout_swap(const std::vector<View>& views,
                                            const MergeDecision& decide,
                                            const RecognitionEvalParams& p) {
  if (auto s = check(p); !s) return s.error();
  const auto groups = by_label(views);
  std::mt19937_64 rng(p.seed);
  std::vector<View> a, b;
  for (const auto& [l, g] : groups) {
    if (g.size() < 2)
      return make_error("invalid_argument", "label '" + l + "' needs at least 2 views", "views");
    std::vector<const View*> s = g;
    std::shuffle(s.begin(), s.end(), rng);
    for (std::size_t i = 0; i < s.size(); ++i) (i % 2 == 0 ? a : b).push_back(*s[i]);
  }
  HoldoutResult res;
  res.confusion = empty_matrix(views);
  auto ab = train_and_test(a, b, decide, p, &res.confusion);
  if (!ab.ok()) return ab.error();
  auto ba = train_and_test(b, a, decide, p, &res.confusion);
  if (!ba.ok()) return ba.error();
  res.accuracy_ab = *ab;
  res.accuracy_ba = *ba;
  res.mean = 0.5 * (*ab + *ba);
  return res;
}

Result<std::vector<LabelledPair>> label_pairs_from_truth(const std::vector<TruthView>& views,
                                                         const BuildParams& params,
                                                         std::size_t max_pairs, std::uint64_t seed,
                                                         const TruthTolerance& tol) {
  std::vector<PreparedCloud> prepared;
  std::vector<std::size_t> usable;
  for (std::size_t i = 0; i < views.size(); ++i) {
    auto p = prepare_cloud(views[i].view.cloud, params.prepare);
    prepared.push_back(p.ok() ? std::move(*p) : PreparedCloud());
    if (p.ok()) usable.push_back(i);
  }
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t a = 0; a < usable.size(); ++a)
    for (std::size_t b = a + 1; b < usable.size(); ++b)
      if (views[usable[a]].view.label == views[usable[b]].view.label)
        pairs.emplace_back(usable[a], usable[b]);
  std::mt19937_64 rng(seed);
  std::shuffle(pairs.begin(), pairs.end(), rng);
  if (max_pairs > 0 && pairs.size() > max_pairs) pairs.resize(max_pairs);
  std::vector<LabelledPair> out;
  for (auto [i, j] : pairs) {
    auto reg = register_clouds(prepared[i], prepared[j], params.registration);
    if (!reg.ok()) return reg.error();
    LabelledPair lp;
    lp.base_view = views[i].view.id;
    lp.target_view = views[j].view.id;
    lp.metrics = compute_merge_metrics(prepared[i], prepared[j], reg->target_to_base, params.delta);
    // a pair of two different objects (a mislabel) is never a correct merge
    lp.correct = reg->ok && views[i].object == views[j].object &&
                 merge_matches_truth(prepared[j], reg->target_to_base, views[i].object_to_base,
                                     views[j].object_to_base, views[j].symmetry, tol);
    out.push_back(lp);
  }
  return out;
}

std::string confusion_svg(const ConfusionMatrix& m) {
  const int cell = 36, left = 140, top = 140;
  const std::size_t n = m.labels.size();
  const int w = left + cell * static_cast<int>(n + 1) + 20,
            h = top + cell * static_cast<int>(n) + 20;
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
    << "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  for (std::size_t r = 0; r < n; ++r) {
    int row_total = 0;
    for (int c : m.counts[r]) row_total += c;
    o << "<text x=\"" << left - 6 << "\" y=\"" << top + cell * r + cell / 2 + 4
      << "\" text-anchor=\"end\">" << xml_escape(m.labels[r]) << "</text>\n";
    for (std::size_t c = 0; c <= n; ++c) {
      const double f = row_total > 0 ? static_cast<double>(m.counts[r][c]) / row_total : 0;
      const int shade = static_cast<int>(255 - 200 * f);
      o << "<rect x=\"" << left + cell * c << "\" y=\"" << top + cell * r << "\" width=\"" << cell
        << "\" height=\"" << cell << "\" fill=\"rgb(" << shade << "," << shade
        << ",255)\" stroke=\"#999\"/>\n";
      if (m.counts[r][c] > 0)
        o << "<text x=\"" << left + cell * c + cell / 2 << "\" y=\""
          << top + cell * r + cell / 2 + 4 << "\" text-anchor=\"middle\">" << m.counts[r][c]
          << "</text>\n";
    }
  }
  for (std::size_t c = 0; c <= n; ++c) {
    const std::string name = c < n ? m.labels[c] : "unknown";
    const int x = left + cell * static_cast<int>(c) + cell / 2;
    o << "<text x=\"" << x << "\" y=\"" << top - 6 << "\" transform=\"rotate(-60 " << x << ","
      << top - 6 << ")\">" << xml_escape(name) << "</text>\n";
  }
  o << "</svg>\n";
  return o.str();
}

std::string bars_svg(const std::vector<GraspSuccessRow>& rows) {
  std::set<std::string> sources;
  for (const auto& r : rows)
    for (const auto& [s, v] : r.success) sources.insert(s);
  const int bar = 14, gap = 16, left = 50, height = 200, top = 20;
  const int group = bar * static_cast<int>(sources.size()) + gap;
  const int w = left + group * static_cast<int>(rows.size()) + 120, h = top + height + 100;
  const char* colours[] = {"#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2"};
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
    << "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  for (int t = 0; t <= 4; ++t) {
    const int y = top + height - height * t / 4;
    o << "<line x1=\"" << left << "\" y1=\"" << y << "\" x2=\"" << w - 110 << "\" y2=\"" << y
      << "\" stroke=\"#ddd\"/><text x=\"" << left - 4 << "\" y=\"" << y + 4
      << "\" text-anchor=\"end\">" << 25 * t << "%</text>\n";
  }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    int k = 0;
    for (const auto& s : sources) {
      auto it = rows[i].success.find(s);
      const double v = it == rows[i].success.end() ? 0 : std::clamp(it->second, 0.0, 1.0);
      const int x = left + group * static_cast<int>(i) + bar * k;
      const int bh = static_cast<int>(v * height);
      o << "<rect x=\"" << x << "\" y=\"" << top + height - bh << "\" width=\"" << bar - 1
        << "\" height=\"" << bh << "\" fill=\"" << colours[k % 5] << "\"/>\n";
      ++k;
    }
    const int x = left + group * static_cast<int>(i) + group / 2 - gap / 2;
    o << "<text x=\"" << x << "\" y=\"" << top + height + 12 << "\" transform=\"rotate(45 " << x
      << "," << top + height + 12 << ")\">" << xml_escape(rows[i].object) << "</text>\n";
  }
  int k = 0;
  for (const auto& s : sources) {
    o << "<rect x=\"" << w - 100 << "\" y=\"" << top + 16 * k
      << "\" width=\"10\" height=\"10\" fill=\"" << colours[k % 5] << "\"/><text x=\"" << w - 85
      << "\" y=\"" << top + 16 * k + 9 << "\">" << xml_escape(s) << "</text>\n";
    ++k;
  }
  o << "</svg>\n";
  return o.str();
}

Result<std::string> write_report(const ReportData& d, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return make_error("io_error", "cannot create report directory: " + ec.message(), "dir");
  auto write = [&](const std::string& name, const std::string& text) -> Status {
    std::ofstream f(std::filesystem::path(dir) / name, std::ios::binary);
    f << text;
    if (!f) return make_error("io_error", "cannot write " + name, "dir");
    return ok_status();
  };
  std::ostringstream md;
  md << "# " << d.title << "\n\n";
  for (const auto& [k, v] : d.notes) md << "- **" << k << "**: " << v << "\n";
  if (!d.notes.empty()) md << "\n";
  for (const auto& [heading, body] : d.lead_sections)
    md << "## " << heading << "\n\n" << body << "\n";
  if (d.classifier) {
    const auto& c = *d.classifier;
    md << "## Merge classifier (C4.5)\n\n"
       << "| figure | ours (cross-validated) | paper |\n|---|---|---|\n"
       << "| accuracy | " << pct(c.cv.accuracy()) << " | 86.8 % |\n"
       << "| false positive rate | " << pct(c.cv.false_positive_rate()) << " | 4.6 % |\n\n"
       << "Chosen: confidence " << c.params.confidence << ", min objects " << c.params.min_objects
       << ", failed-merge weight "
       << (c.params.class_weights.empty() ? 1.0 : c.params.class_weights[0]) << ".\n\n```\n"
       << c.tree.to_text() << "```\n\n";
  }
  if (d.subsampling) {
    const auto& s = *d.subsampling;
    md << "## Recognition: repeated random sub-sampling (" << s.accuracies.size()
       << " iterations)\n\n"
       << "Accuracy " << pct(s.mean) << " ± " << pct(s.sd)
       << " (paper: 88.7 % ± 5.1 %). Per iteration:";
    for (double a : s.accuracies) md << " " << pct(a);
    md << ".\n\n![confusion matrix](confusion_subsampling.svg)\n\n";
    if (auto st = write("confusion_subsampling.svg", confusion_svg(s.confusion)); !st)
      return st.error();
  }
  if (d.holdout) {
    const auto& h = *d.holdout;
    md << "## Recognition: holdout with swap\n\n"
       << "A→B " << pct(h.accuracy_ab) << ", B→A " << pct(h.accuracy_ba) << ", mean " << pct(h.mean)
       << " (paper: 83.93 % on 29 objects).\n\n![confusion matrix](confusion_holdout.svg)\n\n";
    if (auto st = write("confusion_holdout.svg", confusion_svg(h.confusion)); !st)
      return st.error();
  }
  // a table of per-object values, one column per source
  auto table = [&md](const std::vector<GraspSuccessRow>& rows) {
    std::set<std::string> sources;
    for (const auto& r : rows)
      for (const auto& [s, v] : r.success) sources.insert(s);
    md << "| object |";
    for (const auto& s : sources) md << " " << s << " |";
    md << "\n|---|";
    for (std::size_t i = 0; i < sources.size(); ++i) md << "---|";
    md << "\n";
    for (const auto& r : rows) {
      md << "| " << r.object << " |";
      for (const auto& s : sources) {
        auto it = r.success.find(s);
        md << " " << (it == r.success.end() ? std::string("–") : pct(it->second)) << " |";
      }
      md << "\n";
    }
    md << "\n";
  };
  if (!d.grasp_success.empty()) {
    md << "## Grasp success per object\n\n";
    if (!d.grasp_success_text.empty()) md << d.grasp_success_text << "\n\n";
    md << "![grasp success](grasp_success.svg)\n\n";
    table(d.grasp_success);
    if (auto st = write("grasp_success.svg", bars_svg(d.grasp_success)); !st) return st.error();
  }
  for (const ReportBars& b : d.bar_sections) {
    if (b.file.empty() || b.file.find('/') != std::string::npos)
      return make_error("invalid_argument", "bar section file must be a plain file name", "file");
    md << "## " << b.title << "\n\n";
    if (!b.text.empty()) md << b.text << "\n\n";
    if (!b.rows.empty()) {
      md << "![" << b.title << "](" << b.file << ")\n\n";
      table(b.rows);
      if (auto st = write(b.file, bars_svg(b.rows)); !st) return st.error();
    }
  }
  const std::string text = md.str();
  if (auto st = write("report.md", text); !st) return st.error();
  return text;
}

}  // namespace grasplab::learning
