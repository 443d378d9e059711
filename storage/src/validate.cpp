#include "validate.hpp"

#include <cmath>

#include <nlohmann/json.hpp>

namespace grasplab::storage::detail {
namespace {

Error invalid(std::string_view field, std::string msg) {
  return make_error("invalid_argument", std::move(msg), std::string(field));
}

// True when s is well-formed UTF-8 without NUL bytes.
bool valid_utf8(std::string_view s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c == 0) return false;
    std::size_t n = 0;
    if (c < 0x80)
      n = 0;
    else if ((c & 0xe0) == 0xc0 && c >= 0xc2)
      n = 1;
    else if ((c & 0xf0) == 0xe0)
      n = 2;
    else if ((c & 0xf8) == 0xf0 && c <= 0xf4)
      n = 3;
    else
      return false;
    if (n > 0 && i + n >= s.size()) return false;
    for (std::size_t k = 1; k <= n; ++k)
      if ((static_cast<unsigned char>(s[i + k]) & 0xc0) != 0x80) return false;
    i += n + 1;
  }
  return true;
}

}  // namespace

Status check_text(std::string_view field, std::string_view s, std::size_t min, std::size_t max) {
  if (s.size() < min || s.size() > max)
    return invalid(field, std::string(field) + " must be " + std::to_string(min) + ".." +
                              std::to_string(max) + " bytes long (got " + std::to_string(s.size()) +
                              ")");
  if (!valid_utf8(s))
    return invalid(field, std::string(field) + " must be UTF-8 text without NUL bytes");
  return ok_status();
}

Status check_opt_text(std::string_view field, const std::optional<std::string>& s, std::size_t min,
                      std::size_t max) {
  return s ? check_text(field, *s, min, max) : ok_status();
}

Status check_token(std::string_view field, std::string_view s, std::size_t max) {
  if (s.empty() || s.size() > max)
    return invalid(field, std::string(field) + " must be 1.." + std::to_string(max) +
                              " bytes long (got " + std::to_string(s.size()) + ")");
  for (char c : s) {
    const bool ok =
        (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.' || c == '-';
    if (!ok) return invalid(field, std::string(field) + " may only contain [a-z0-9_.-]");
  }
  return ok_status();
}

Status check_json(std::string_view field, std::string_view s, std::size_t max) {
  if (s.size() > max)
    return invalid(field, std::string(field) + " must be at most " + std::to_string(max) +
                              " bytes of JSON (got " + std::to_string(s.size()) + ")");
  if (!nlohmann::json::accept(s))
    return invalid(field, std::string(field) + " is not a valid JSON document");
  return ok_status();
}

Status check_id(std::string_view field, std::int64_t id) {
  if (id <= 0) return invalid(field, std::string(field) + " must be a positive id");
  return ok_status();
}

Status check_opt_id(std::string_view field, const std::optional<std::int64_t>& id) {
  return id ? check_id(field, *id) : ok_status();
}

Status check_range(std::string_view field, std::int64_t v, std::int64_t lo, std::int64_t hi) {
  if (v < lo || v > hi)
    return invalid(field, std::string(field) + " must be in " + std::to_string(lo) + ".." +
                              std::to_string(hi) + " (got " + std::to_string(v) + ")");
  return ok_status();
}

Status check_limit(std::int64_t limit) {
  return check_range("limit", limit, 1, kMaxListLimit);
}

Status check_pose(std::string_view field, const Pose& p) {
  const std::string f(field);
  if (!is_finite(p.position))
    return invalid(f + ".position", f + ".position must be finite (no NaN or infinity)");
  if (!is_finite(p.orientation))
    return invalid(f + ".orientation", f + ".orientation must be finite (no NaN or infinity)");
  const Quaternion& q = p.orientation;
  const double n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  if (std::abs(n - 1.0) > 0.01)
    return invalid(f + ".orientation",
                   f + ".orientation must be a unit quaternion (norm " + std::to_string(n) + ")");
  if (std::abs(p.position.x) > 1e4 || std::abs(p.position.y) > 1e4 || std::abs(p.position.z) > 1e4)
    return invalid(f + ".position", f + ".position must be within 10 km of the origin");
  return check_text(f + ".frame", p.frame, 1, kMaxFrameName);
}

Status check_cloud(std::string_view field, const PointCloud& c) {
  const std::string f(field);
  if (c.points.empty() || c.points.size() > kMaxCloudPoints)
    return invalid(f, f + " must have 1.." + std::to_string(kMaxCloudPoints) + " points (got " +
                          std::to_string(c.points.size()) + ")");
  if (Status st = check_text(f + ".frame", c.frame, 1, kMaxFrameName); !st.ok()) return st;
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const ColoredPoint& p = c.points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return invalid(f, f + " point " + std::to_string(i) + " has a non-finite coordinate");
  }
  return ok_status();
}

Status check_pressure(std::string_view field, const PressureArray& a) {
  const std::string f(field);
  if (a.rows > kMaxPressureDim || a.cols > kMaxPressureDim)
    return invalid(f, f + " must be at most 64 x 64 cells");
  if (a.values.size() != static_cast<std::size_t>(a.rows) * a.cols)
    return invalid(f + ".values", f + ".values must hold rows * cols = " +
                                      std::to_string(static_cast<int>(a.rows) * a.cols) +
                                      " values (got " + std::to_string(a.values.size()) + ")");
  for (std::size_t i = 0; i < a.values.size(); ++i)
    if (!std::isfinite(a.values[i]))
      return invalid(f + ".values", f + ".values[" + std::to_string(i) + "] is not finite");
  return ok_status();
}

Status check_jpeg(std::string_view field, const std::vector<std::uint8_t>& jpeg) {
  const std::string f(field);
  if (jpeg.empty()) return ok_status();
  if (jpeg.size() > kMaxImageBytes)
    return invalid(f, f + " must be at most " + std::to_string(kMaxImageBytes) + " bytes (got " +
                          std::to_string(jpeg.size()) + ")");
  if (jpeg.size() < 4 || jpeg[0] != 0xff || jpeg[1] != 0xd8 || jpeg[2] != 0xff)
    return invalid(f, f + " is not a JPEG image (must start with FF D8 FF)");
  return ok_status();
}

}  // namespace grasplab::storage::detail
