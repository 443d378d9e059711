// C4.5 induction, pruning, printing, JSON; merge classifier selection.
#include "grasplab/learning/decision_tree.hpp"

#include "grasplab/core/stats.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>
#include <sstream>

namespace grasplab::learning {
namespace {

using Node = DecisionTree::Node;

double entropy(const std::vector<double>& w) {
  double tot = 0, h = 0;
  for (double x : w) tot += x;
  if (tot <= 0) return 0;
  for (double x : w)
    if (x > 0) h -= x / tot * std::log2(x / tot);
  return h;
}
double sum(const std::vector<double>& w) {
  return std::accumulate(w.begin(), w.end(), 0.0);
}
int argmax(const std::vector<double>& w) {
  return static_cast<int>(std::max_element(w.begin(), w.end()) - w.begin());
}



struct Builder {
  const TreeDataset& data;
  const C45Params& params;
  std::vector<double> w;  // effective case weights (case weight * class weight)
  int classes;

  std::vector<double> dist(const std::vector<int>& cases) const {
    std::vector<double> d(static_cast<std::size_t>(classes), 0.0);
    for (int i : cases)
      d[static_cast<std::size_t>(data.labels[static_cast<std::size_t>(i)])] +=
          w[static_cast<std::size_t>(i)];
    return d;
  }

  struct Split {
    int attribute = -1;
    double threshold = 0;
    double gain = 0, ratio = 0;
  };

  // Best binary threshold of a numeric attribute (gain already penalised).
  Split numeric_split(const std::vector<int>& cases, int a, const std::vector<double>& parent,
                      double total) const {
    Split best;
    best.attribute = a;
    std::vector<int> order = cases;
    std::sort(order.begin(), order.end(), [&](int u, int v) {
      return data.rows[static_cast<std::size_t>(u)][static_cast<std::size_t>(a)] <
             data.rows[static_cast<std::size_t>(v)][static_cast<std::size_t>(a)];
    });
    // C4.5's minimum per side: 10% of the average class weight, within [min_objects, 25]
    const double min_split =
        std::clamp(0.1 * total / classes, params.min_objects, std::max(params.min_objects, 25.0));
    std::vector<double> left(static_cast<std::size_t>(classes), 0.0);
    const double h = entropy(parent);
    double best_gain = -1;
    int thresholds = 0;
    double lw = 0;
    for (std::size_t k = 0; k + 1 < order.size(); ++k) {
      const auto i = static_cast<std::size_t>(order[k]);
      left[static_cast<std::size_t>(data.labels[i])] += w[i];
      lw += w[i];
      const double v = data.rows[i][static_cast<std::size_t>(a)];
      const double vn =
          data.rows[static_cast<std::size_t>(order[k + 1])][static_cast<std::size_t>(a)];
      if (vn <= v) continue;  // not a boundary between distinct values
      const double rw = total - lw;
      if (lw < min_split || rw < min_split) continue;
      ++thresholds;
      std::vector<double> right(static_cast<std::size_t>(classes));
      for (int c = 0; c < classes; ++c)
        right[static_cast<std::size_t>(c)] =
            parent[static_cast<std::size_t>(c)] - left[static_cast<std::size_t>(c)];
      const double g = h - (lw / total) * entropy(left) - (rw / total) * entropy(right);
      if (g > best_gain + 1e-12) {
        best_gain = g;
        best.threshold = 0.5 * (v + vn);
        const double pl = lw / total, pr = rw / total;
        const double si = -(pl * std::log2(pl) + pr * std::log2(pr));
        best.ratio = si > 0 ? si : 0;  // split info stored temporarily
      }
    }
    if (thresholds == 0 || best_gain <= 0) {
      best.attribute = -1;
      return best;
    }
    best.gain = best_gain - std::log2(static_cast<double>(thresholds)) / total;
    const double si = best.ratio;
    best.ratio = (best.gain > 0 && si > 0) ? best.gain / si : 0;
    if (best.gain <= 0) best.attribute = -1;
    return best;
  }

  Split nominal_split(const std::vector<int>& cases, int a, const std::vector<double>& parent,
                      double total) const {
    Split s;
    const auto nv = data.nominal_values[static_cast<std::size_t>(a)].size();
    std::vector<std::vector<double>> part(
        nv, std::vector<double>(static_cast<std::size_t>(classes), 0.0));
    for (int i : cases) {
      const auto v = static_cast<std::size_t>(
          data.rows[static_cast<std::size_t>(i)][static_cast<std::size_t>(a)]);
      part[v][static_cast<std::size_t>(data.labels[static_cast<std::size_t>(i)])] +=
          w[static_cast<std::size_t>(i)];
    }
    int big = 0;
    double g = entropy(parent), si = 0;
    for (const auto& p : part) {
      const double pw = sum(p);
      if (pw >= params.min_objects) ++big;
      if (pw <= 0) continue;
      g -= pw / total * entropy(p);
      si -= pw / total * std::log2(pw / total);
    }
    if (big < 2 || g <= 0 || si <= 0) return s;
    s.attribute = a;
    s.gain = g;
    s.ratio = g / si;
    return s;
  }

  std::unique_ptr<Node> build(const std::vector<int>& cases) {
    auto n = std::make_unique<Node>();
    n->class_weight = dist(cases);
    n->majority = argmax(n->class_weight);
    const double total = sum(n->class_weight);
    if (total < 2 * params.min_objects ||
        n->class_weight[static_cast<std::size_t>(n->majority)] >= total - 1e-9)
      return n;
    // candidate splits; only those with at least average gain compete on ratio
    std::vector<Split> splits;
    for (std::size_t a = 0; a < data.attribute_names.size(); ++a) {
      Split s = data.nominal_values[a].empty()
                    ? numeric_split(cases, static_cast<int>(a), n->class_weight, total)
                    : nominal_split(cases, static_cast<int>(a), n->class_weight, total);
      if (s.attribute >= 0) splits.push_back(s);
    }
    if (splits.empty()) return n;
    double avg = 0;
    for (const auto& s : splits) avg += s.gain;
    avg /= static_cast<double>(splits.size());
    const Split* best = nullptr;
    for (const auto& s : splits)
      if (s.gain >= avg - 1e-3 && (!best || s.ratio > best->ratio + 1e-12)) best = &s;
    if (!best) return n;
    n->attribute = best->attribute;
    const auto a = static_cast<std::size_t>(best->attribute);
    n->nominal = !data.nominal_values[a].empty();
    n->threshold = best->threshold;
    const std::size_t branches = n->nominal ? data.nominal_values[a].size() : 2;
    std::vector<std::vector<int>> sub(branches);
    for (int i : cases) {
      const double v = data.rows[static_cast<std::size_t>(i)][a];
      sub[n->nominal ? static_cast<std::size_t>(v) : (v <= n->threshold ? 0 : 1)].push_back(i);
    }
    for (auto& s : sub) {
      if (s.empty()) {
        // an empty branch predicts the parent's majority
        auto leaf = std::make_unique<Node>();
        leaf->class_weight.assign(static_cast<std::size_t>(classes), 0.0);
        leaf->majority = n->majority;
        n->children.push_back(std::move(leaf));
      } else {
        n->children.push_back(build(s));
      }
    }
    // a split that does not reduce training errors is collapsed (as C4.5)
    if (errors(*n) >= total - n->class_weight[static_cast<std::size_t>(n->majority)] - 1e-9) {
      n->children.clear();
      n->attribute = -1;
    }
    return n;
  }

  static double leaf_errors(const Node& n) {
    return sum(n.class_weight) -
           (n.class_weight.empty() ? 0 : n.class_weight[static_cast<std::size_t>(n.majority)]);
  }
  static double errors(const Node& n) {
    if (n.attribute < 0) return leaf_errors(n);
    double e = 0;
    for (const auto& c : n.children) e += errors(*c);
    return e;
  }

  // Error-based pruning; returns the node's estimated errors.
  double prune(Node& n) const {
    const double total = sum(n.class_weight);
    const double le = leaf_errors(n);
    const double leaf_est = le + pessimistic_extra_errors(total, le, params.confidence);
    if (n.attribute < 0) return leaf_est;
    double sub = 0;
    for (auto& c : n.children) sub += prune(*c);
    if (leaf_est <= sub + 0.1) {
      n.children.clear();
      n.attribute = -1;
      return leaf_est;
    }
    return sub;
  }
};

int count_leaves(const Node* n) {
  if (!n) return 0;
  if (n->attribute < 0) return 1;
  int s = 0;
  for (const auto& c : n->children) s += count_leaves(c.get());
  return s;
}
int count_nodes(const Node* n) {
  if (!n) return 0;
  int s = 1;
  for (const auto& c : n->children) s += count_nodes(c.get());
  return s;
}
int node_depth(const Node* n) {
  if (!n || n->attribute < 0) return 0;
  int d = 0;
  for (const auto& c : n->children) d = std::max(d, node_depth(c.get()));
  return d + 1;
}
std::unique_ptr<Node> clone(const Node* n) {
  if (!n) return nullptr;
  auto c = std::make_unique<Node>();
  c->attribute = n->attribute;
  c->threshold = n->threshold;
  c->nominal = n->nominal;
  c->class_weight = n->class_weight;
  c->majority = n->majority;
  for (const auto& ch : n->children) c->children.push_back(clone(ch.get()));
  return c;
}

nlohmann::json node_json(const Node& n) {
  nlohmann::json j;
  j["weights"] = n.class_weight;
  j["class"] = n.majority;
  if (n.attribute >= 0) {
    j["attribute"] = n.attribute;
    j["nominal"] = n.nominal;
    if (!n.nominal) j["threshold"] = n.threshold;
    j["children"] = nlohmann::json::array();
    for (const auto& c : n.children) j["children"].push_back(node_json(*c));
  }
  return j;
}

std::unique_ptr<Node> node_from_json(const nlohmann::json& j, std::size_t attrs,
                                     std::size_t classes, int depth) {
  if (depth > 200) throw std::runtime_error("tree too deep");
  auto n = std::make_unique<Node>();
  n->class_weight = j.at("weights").get<std::vector<double>>();
  n->majority = j.at("class").get<int>();
  if (n->class_weight.size() != classes || n->majority < 0 ||
      static_cast<std::size_t>(n->majority) >= classes)
    throw std::runtime_error("bad class data");
  if (j.contains("attribute")) {
    n->attribute = j.at("attribute").get<int>();
    if (n->attribute < 0 || static_cast<std::size_t>(n->attribute) >= attrs)
      throw std::runtime_error("bad attribute");
    n->nominal = j.at("nominal").get<bool>();
    if (!n->nominal) n->threshold = j.at("threshold").get<double>();
    for (const auto& c : j.at("children"))
      n->children.push_back(node_from_json(c, attrs, classes, depth + 1));
    if (n->children.empty() || (!n->nominal && n->children.size() != 2))
      throw std::runtime_error("bad children");
  }
  return n;
}

std::string fmt(double v) {
  std::ostringstream o;
  o << std::setprecision(6) << v;
  return o.str();
}

}  // namespace

double pessimistic_extra_errors(double n, double e, double cf) {
  if (n <= 0 || cf > 0.5 || cf <= 0) return 0;
  if (e < 1) {
    const double base = n * (1 - std::pow(cf, 1 / n));
    if (e == 0) return base;
    return base + e * (pessimistic_extra_errors(n, 1, cf) - base);
  }
  if (e + 0.5 >= n) return std::max(n - e, 0.0);
  const double z = normal_quantile(1 - cf);
  const double f = (e + 0.5) / n;
  const double r = (f + z * z / (2 * n) + z * std::sqrt(f / n - f * f / n + z * z / (4 * n * n))) /
                   (1 + z * z / n);
  return r * n - e;
}

DecisionTree::DecisionTree(const DecisionTree& o)
    : root_(clone(o.root_.get())),
      attribute_names_(o.attribute_names_),
      nominal_values_(o.nominal_values_),
      class_names_(o.class_names_) {}
DecisionTree& DecisionTree::operator=(const DecisionTree& o) {
  if (this != &o) {
    root_ = clone(o.root_.get());
    attribute_names_ = o.attribute_names_;
    nominal_values_ = o.nominal_values_;
    class_names_ = o.class_names_;
  }
  return *this;
}

int DecisionTree::predict(const std::vector<double>& row) const {
  const Node* n = root_.get();
  if (!n) return 0;
  while (n->attribute >= 0) {
    const auto a = static_cast<std::size_t>(n->attribute);
    const double v = a < row.size() ? row[a] : 0.0;
    std::size_t b = 0;
    if (n->nominal) {
      b = (v >= 0 && v < static_cast<double>(n->children.size())) ? static_cast<std::size_t>(v) : 0;
    } else {
      b = v <= n->threshold
              ? 0
              : 1;  // NaN goes right: "greater" is the conservative side only by convention
    }
    n = n->children[b].get();
  }
  return n->majority;
}

int DecisionTree::leaves() const {
  return count_leaves(root_.get());
}
int DecisionTree::size() const {
  return count_nodes(root_.get());
}
int DecisionTree::depth() const {
  return node_depth(root_.get());
}

std::string DecisionTree::to_text() const {
  std::ostringstream out;
  std::function<void(const Node&, int)> rec = [&](const Node& n, int indent) {
    const auto a = static_cast<std::size_t>(n.attribute);
    for (std::size_t b = 0; b < n.children.size(); ++b) {
      for (int i = 0; i < indent; ++i) out << "|   ";
      out << attribute_names_[a];
      if (n.nominal)
        out << " = " << nominal_values_[a][b];
      else
        out << (b == 0 ? " <= " : " > ") << fmt(n.threshold);
      const Node& c = *n.children[b];
      if (c.attribute < 0) {
        const double tot = sum(c.class_weight);
        const double err =
            tot -
            (c.class_weight.empty() ? 0 : c.class_weight[static_cast<std::size_t>(c.majority)]);
        out << ": " << class_names_[static_cast<std::size_t>(c.majority)] << " (" << fmt(tot);
        if (err > 1e-9) out << "/" << fmt(err);
        out << ")\n";
      } else {
        out << "\n";
        rec(c, indent + 1);
      }
    }
  };
  if (!root_) return "(empty tree)\n";
  if (root_->attribute < 0) {
    out << ": " << class_names_[static_cast<std::size_t>(root_->majority)] << " ("
        << fmt(sum(root_->class_weight)) << ")\n";
  } else {
    rec(*root_, 0);
  }
  return out.str();
}

std::string DecisionTree::to_json() const {
  nlohmann::json j;
  j["format"] = "grasplab.c45.v1";
  j["attributes"] = attribute_names_;
  j["nominal_values"] = nominal_values_;
  j["classes"] = class_names_;
  j["root"] = root_ ? node_json(*root_) : nlohmann::json();
  return j.dump();
}

Result<DecisionTree> DecisionTree::from_json(const std::string& text) {
  try {
    const auto j = nlohmann::json::parse(text);
    if (j.at("format") != "grasplab.c45.v1")
      return make_error("corrupt", "not a grasplab C4.5 tree", "format");
    DecisionTree t;
    t.attribute_names_ = j.at("attributes").get<std::vector<std::string>>();
    t.nominal_values_ = j.at("nominal_values").get<std::vector<std::vector<std::string>>>();
    t.class_names_ = j.at("classes").get<std::vector<std::string>>();
    if (t.nominal_values_.size() != t.attribute_names_.size() || t.class_names_.empty())
      return make_error("corrupt", "tree header is inconsistent", "attributes");
    if (!j.at("root").is_null())
      t.root_ = node_from_json(j.at("root"), t.attribute_names_.size(), t.class_names_.size(), 0);
    return t;
  } catch (const std::exception& e) {
    return make_error("corrupt", std::string("tree JSON: ") + e.what(), "tree");
  }
}

Result<DecisionTree> train_c45(const TreeDataset& data, const C45Params& params) {
  if (!(params.confidence > 0 && params.confidence <= 0.5))
    return make_error("invalid_argument", "confidence must be in (0, 0.5]", "confidence");
  if (!(params.min_objects >= 1 && params.min_objects <= 1e6))
    return make_error("invalid_argument", "min_objects must be >= 1", "min_objects");
  if (data.rows.empty()) return make_error("invalid_argument", "no training cases", "rows");
  if (data.class_names.size() < 2)
    return make_error("invalid_argument", "at least two classes needed", "class_names");
  if (data.labels.size() != data.rows.size())
    return make_error("invalid_argument", "one label per row needed", "labels");
  if (!data.weights.empty() && data.weights.size() != data.rows.size())
    return make_error("invalid_argument", "one weight per row needed", "weights");
  if (data.nominal_values.size() != data.attribute_names.size())
    return make_error("invalid_argument", "nominal_values must have one entry per attribute",
                      "nominal_values");
  if (!params.class_weights.empty() && params.class_weights.size() != data.class_names.size())
    return make_error("invalid_argument", "one class weight per class needed", "class_weights");
  for (std::size_t i = 0; i < data.rows.size(); ++i) {
    const auto& r = data.rows[i];
    const std::string f = "rows[" + std::to_string(i) + "]";
    if (r.size() != data.attribute_names.size())
      return make_error("invalid_argument", "row has the wrong number of attributes", f);
    for (std::size_t a = 0; a < r.size(); ++a) {
      if (!std::isfinite(r[a])) return make_error("invalid_argument", "value is not finite", f);
      if (!data.nominal_values[a].empty() &&
          (r[a] < 0 || r[a] >= static_cast<double>(data.nominal_values[a].size()) ||
           r[a] != std::floor(r[a])))
        return make_error("invalid_argument", "nominal value index out of range", f);
    }
    if (data.labels[i] < 0 || static_cast<std::size_t>(data.labels[i]) >= data.class_names.size())
      return make_error("invalid_argument", "label out of range",
                        "labels[" + std::to_string(i) + "]");
  }
  Builder b{data, params, {}, static_cast<int>(data.class_names.size())};
  b.w.resize(data.rows.size());
  for (std::size_t i = 0; i < data.rows.size(); ++i) {
    const double cw = params.class_weights.empty()
                          ? 1.0
                          : params.class_weights[static_cast<std::size_t>(data.labels[i])];
    b.w[i] = (data.weights.empty() ? 1.0 : data.weights[i]) * cw;
    if (!(b.w[i] > 0 && std::isfinite(b.w[i])))
      return make_error("invalid_argument", "weights must be positive", "weights");
  }
  std::vector<int> all(data.rows.size());
  std::iota(all.begin(), all.end(), 0);
  DecisionTree t;
  t.root_ = b.build(all);
  if (params.prune) b.prune(*t.root_);
  t.attribute_names_ = data.attribute_names;
  t.nominal_values_ = data.nominal_values;
  t.class_names_ = data.class_names;
  return t;
}

double BinaryScores::accuracy() const {
  const int n = tp + fp + tn + fn;
  return n > 0 ? static_cast<double>(tp + tn) / n : 0;
}
double BinaryScores::false_positive_rate() const {
  return fp + tn > 0 ? static_cast<double>(fp) / (fp + tn) : 0;
}
double BinaryScores::true_positive_rate() const {
  return tp + fn > 0 ? static_cast<double>(tp) / (tp + fn) : 0;
}

Result<BinaryScores> cross_validate(const TreeDataset& data, const C45Params& params, int folds,
                                    std::uint64_t seed) {
  if (folds < 2 || folds > 100)
    return make_error("invalid_argument", "folds must be in [2, 100]", "folds");
  if (data.class_names.size() != 2)
    return make_error("invalid_argument", "cross_validate needs two classes", "class_names");
  if (data.rows.size() < static_cast<std::size_t>(folds))
    return make_error("invalid_argument", "fewer cases than folds", "rows");
  // stratified assignment: shuffle each class, deal round-robin
  std::mt19937_64 rng(seed);
  std::vector<int> fold_of(data.rows.size());
  int next = 0;
  for (int c = 0; c < 2; ++c) {
    std::vector<int> idx;
    for (std::size_t i = 0; i < data.rows.size(); ++i)
      if (data.labels[i] == c) idx.push_back(static_cast<int>(i));
    std::shuffle(idx.begin(), idx.end(), rng);
    for (int i : idx) fold_of[static_cast<std::size_t>(i)] = next++ % folds;
  }
  BinaryScores s;
  for (int f = 0; f < folds; ++f) {
    TreeDataset train = data;
    train.rows.clear();
    train.labels.clear();
    train.weights.clear();
    for (std::size_t i = 0; i < data.rows.size(); ++i) {
      if (fold_of[i] == f) continue;
      train.rows.push_back(data.rows[i]);
      train.labels.push_back(data.labels[i]);
      if (!data.weights.empty()) train.weights.push_back(data.weights[i]);
    }
    if (train.rows.empty()) continue;
    auto tree = train_c45(train, params);
    if (!tree.ok()) return tree.error();
    for (std::size_t i = 0; i < data.rows.size(); ++i) {
      if (fold_of[i] != f) continue;
      const int p = tree->predict(data.rows[i]);
      const int y = data.labels[i];
      if (p == 1 && y == 1)
        ++s.tp;
      else if (p == 1 && y == 0)
        ++s.fp;
      else if (p == 0 && y == 0)
        ++s.tn;
      else
        ++s.fn;
    }
  }
  return s;
}

TreeDataset merge_dataset(const std::vector<MergeMetrics>& metrics,
                          const std::vector<bool>& correct) {
  TreeDataset d;
  for (const char* n : MergeMetrics::names()) d.attribute_names.emplace_back(n);
  d.nominal_values.assign(MergeMetrics::kCount, {});
  d.class_names = {"failed", "merge"};
  for (std::size_t i = 0; i < metrics.size() && i < correct.size(); ++i) {
    const auto v = metrics[i].to_vector();
    d.rows.emplace_back(v.begin(), v.end());
    d.labels.push_back(correct[i] ? 1 : 0);
  }
  return d;
}

bool MergeClassifier::accept(const MergeMetrics& m) const {
  const auto v = m.to_vector();
  return tree.predict(std::vector<double>(v.begin(), v.end())) == 1;
}

std::string MergeClassifier::report() const {
  std::ostringstream o;
  o << "C4.5 merge classifier: confidence " << params.confidence << ", min objects "
    << params.min_objects << ", failed-merge weight "
    << (params.class_weights.empty() ? 1.0 : params.class_weights[0]) << "\n";
  o << "cross-validated accuracy " << fmt(100 * cv.accuracy()) << " %, false positive rate "
    << fmt(100 * cv.false_positive_rate()) << " % (tp " << cv.tp << ", fp " << cv.fp << ", tn "
    << cv.tn << ", fn " << cv.fn << ")\n";
  o << "tree: " << tree.leaves() << " leaves, " << tree.size() << " nodes\n" << tree.to_text();
  return o.str();
}

Result<MergeClassifier> select_merge_classifier(const std::vector<MergeMetrics>& metrics,
                                                const std::vector<bool>& correct, int folds,
                                                std::uint64_t seed, double max_accuracy_loss) {
  if (metrics.size() != correct.size())
    return make_error("invalid_argument", "one label per metrics row needed", "labels");
  const TreeDataset d = merge_dataset(metrics, correct);
  int pos = 0;
  for (bool c : correct) pos += c ? 1 : 0;
  if (pos == 0 || pos == static_cast<int>(correct.size()))
    return make_error("invalid_argument", "training pairs must include correct and failed merges",
                      "labels");
  folds = std::min<int>(folds, static_cast<int>(std::min<std::size_t>(pos, correct.size() - pos)));
  folds = std::max(folds, 2);
  MergeClassifier out;
  for (double cf : {0.05, 0.1, 0.25, 0.5})
    for (double mo : {2.0, 5.0})
      for (double fpw : {1.0, 2.0, 4.0}) {
        C45Params p;
        p.confidence = cf;
        p.min_objects = mo;
        p.class_weights = {fpw, 1.0};
        auto cv = cross_validate(d, p, folds, seed);
        if (!cv.ok()) return cv.error();
        out.candidates.push_back({p, *cv});
      }
  double best_acc = 0;
  for (const auto& c : out.candidates) best_acc = std::max(best_acc, c.cv.accuracy());
  const MergeClassifierCandidate* pick = nullptr;
  for (const auto& c : out.candidates) {
    if (c.cv.accuracy() < best_acc - max_accuracy_loss - 1e-12) continue;
    if (!pick || c.cv.false_positive_rate() < pick->cv.false_positive_rate() - 1e-12 ||
        (std::abs(c.cv.false_positive_rate() - pick->cv.false_positive_rate()) <= 1e-12 &&
         c.cv.accuracy() > pick->cv.accuracy()))
      pick = &c;
  }
  out.params = pick->params;
  out.cv = pick->cv;
  auto tree = train_c45(d, out.params);
  if (!tree.ok()) return tree.error();
  out.tree = std::move(*tree);
  return out;
}

}  // namespace grasplab::learning
