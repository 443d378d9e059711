// Process metrics rendered in the Prometheus text exposition format (0.0.4)
// at GET /metrics. Thread-safe; cheap enough to update on every request.
//
// Families are registered once with a name, help text and type; samples are
// keyed by their rendered label set, e.g. `route="/api/studies",status="200"`.
// Label values must be bounded (route patterns, not raw paths) so memory
// stays bounded; at most kMaxSeriesPerFamily series per family are kept
// (further label sets are folded into one `overflow="true"` series).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <string_view>

namespace grasplab::server {

class Metrics {
 public:
  static constexpr std::size_t kMaxSeriesPerFamily = 2048;

  // type is "counter" or "gauge". Re-registering keeps the existing samples.
  void describe(const std::string& name, std::string help, std::string type);
  // Adds `delta` to the sample (creates it at 0). Counters must not go down.
  void add(const std::string& name, const std::string& labels, double delta = 1.0);
  void set(const std::string& name, const std::string& labels, double value);
  double value(const std::string& name, const std::string& labels = {}) const;
  // A gauge computed at scrape time (e.g. active auth sessions, queue length).
  // The callback must be thread-safe and must not call back into Metrics.
  void gauge_callback(const std::string& name, std::string help, std::function<double()> fn);

  std::string render() const;

  // Escapes a label value for the text format (backslash, quote, newline).
  static std::string escape_label(std::string_view v);

 private:
  struct Family {
    std::string help;
    std::string type = "counter";
    std::map<std::string, double> samples;
    std::function<double()> callback;
  };
  mutable std::mutex mu_;
  std::map<std::string, Family> families_;
};

}  // namespace grasplab::server
