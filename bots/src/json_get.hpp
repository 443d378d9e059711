// Safe readers for JSON the server sent: a missing key or a value of the
// wrong type gives the default, never an exception.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace grasplab::bots {

inline const nlohmann::json& jget(const nlohmann::json& j, const char* key) {
  static const nlohmann::json kNull;
  if (!j.is_object()) return kNull;
  auto it = j.find(key);
  return it == j.end() ? kNull : *it;
}
inline std::int64_t jint(const nlohmann::json& j, const char* key, std::int64_t def = 0) {
  const nlohmann::json& v = jget(j, key);
  return v.is_number_integer() ? v.get<std::int64_t>() : def;
}
inline double jnum(const nlohmann::json& j, const char* key, double def = 0) {
  const nlohmann::json& v = jget(j, key);
  return v.is_number() ? v.get<double>() : def;
}
inline std::string jstr(const nlohmann::json& j, const char* key, const std::string& def = {}) {
  const nlohmann::json& v = jget(j, key);
  return v.is_string() ? v.get<std::string>() : def;
}
inline bool jbool(const nlohmann::json& j, const char* key, bool def = false) {
  const nlohmann::json& v = jget(j, key);
  return v.is_boolean() ? v.get<bool>() : def;
}

}  // namespace grasplab::bots

#include <chrono>

namespace grasplab::bots {

// Seconds (double, clamped to 0..1e7) as a steady_clock duration.
inline std::chrono::steady_clock::duration wall_seconds(double s) {
  if (!(s > 0)) s = 0;
  if (s > 1e7) s = 1e7;
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(s));
}

}  // namespace grasplab::bots
