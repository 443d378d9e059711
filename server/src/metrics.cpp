#include "grasplab/server/metrics.hpp"

#include <cmath>
#include <cstdio>
#include <vector>

namespace grasplab::server {

void Metrics::describe(const std::string& name, std::string help, std::string type) {
  std::lock_guard lock(mu_);
  auto& f = families_[name];
  f.help = std::move(help);
  f.type = std::move(type);
}

void Metrics::add(const std::string& name, const std::string& labels, double delta) {
  std::lock_guard lock(mu_);
  auto& f = families_[name];
  auto it = f.samples.find(labels);
  if (it == f.samples.end()) {
    if (f.samples.size() >= kMaxSeriesPerFamily) {
      f.samples["overflow=\"true\""] += delta;
      return;
    }
    it = f.samples.emplace(labels, 0.0).first;
  }
  it->second += delta;
}

void Metrics::set(const std::string& name, const std::string& labels, double value) {
  std::lock_guard lock(mu_);
  auto& f = families_[name];
  if (f.samples.size() >= kMaxSeriesPerFamily && !f.samples.count(labels)) return;
  f.samples[labels] = value;
}

double Metrics::value(const std::string& name, const std::string& labels) const {
  std::lock_guard lock(mu_);
  auto it = families_.find(name);
  if (it == families_.end()) return 0.0;
  auto s = it->second.samples.find(labels);
  return s == it->second.samples.end() ? 0.0 : s->second;
}

void Metrics::gauge_callback(const std::string& name, std::string help,
                             std::function<double()> fn) {
  std::lock_guard lock(mu_);
  auto& f = families_[name];
  f.help = std::move(help);
  f.type = "gauge";
  f.callback = std::move(fn);
}

std::string Metrics::escape_label(std::string_view v) {
  std::string out;
  out.reserve(v.size());
  for (char c : v) {
    if (c == '\\')
      out += "\\\\";
    else if (c == '"')
      out += "\\\"";
    else if (c == '\n')
      out += "\\n";
    else
      out.push_back(c);
  }
  return out;
}

namespace {
std::string format_number(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[64];
  if (v == std::floor(v) && std::fabs(v) < 1e15) {
    std::snprintf(buf, sizeof buf, "%.0f", v);
  } else {
    std::snprintf(buf, sizeof buf, "%.9g", v);
  }
  return buf;
}
}  // namespace

std::string Metrics::render() const {
  // copy callbacks out so they run without the lock
  std::vector<std::pair<std::string, std::function<double()>>> callbacks;
  std::string out;
  {
    std::lock_guard lock(mu_);
    for (const auto& [name, f] : families_) {
      if (f.callback) {
        callbacks.emplace_back(name, f.callback);
        continue;
      }
      if (!f.help.empty()) out += "# HELP " + name + " " + f.help + "\n";
      out += "# TYPE " + name + " " + f.type + "\n";
      if (f.samples.empty() && f.type == "gauge") out += name + " 0\n";
      for (const auto& [labels, v] : f.samples) {
        out += name;
        if (!labels.empty()) out += "{" + labels + "}";
        out += " " + format_number(v) + "\n";
      }
    }
  }
  for (const auto& [name, fn] : callbacks) {
    double v = 0.0;
    try {
      v = fn();
    } catch (...) {
      v = std::nan("");
    }
    std::string help;
    {
      std::lock_guard lock(mu_);
      auto it = families_.find(name);
      if (it != families_.end()) help = it->second.help;
    }
    if (!help.empty()) out += "# HELP " + name + " " + help + "\n";
    out += "# TYPE " + name + " gauge\n" + name + " " + format_number(v) + "\n";
  }
  return out;
}

}  // namespace grasplab::server
