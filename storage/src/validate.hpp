// Internal: input checks shared by the backends. Each returns an Error
// "invalid_argument" naming the field and the allowed range.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::storage::detail {

Status check_text(std::string_view field, std::string_view s, std::size_t min, std::size_t max);
Status check_opt_text(std::string_view field, const std::optional<std::string>& s, std::size_t min,
                      std::size_t max);
// Token-like names: [a-z0-9_.-], 1..max.
Status check_token(std::string_view field, std::string_view s, std::size_t max);
Status check_json(std::string_view field, std::string_view s, std::size_t max);
Status check_id(std::string_view field, std::int64_t id);
Status check_opt_id(std::string_view field, const std::optional<std::int64_t>& id);
Status check_range(std::string_view field, std::int64_t v, std::int64_t lo, std::int64_t hi);
Status check_limit(std::int64_t limit);
// Finite, |q| within 1 +- 0.01, frame 1..kMaxFrameName.
Status check_pose(std::string_view field, const Pose& p);
Status check_cloud(std::string_view field, const PointCloud& c);
Status check_pressure(std::string_view field, const PressureArray& a);
Status check_jpeg(std::string_view field, const std::vector<std::uint8_t>& jpeg);

}  // namespace grasplab::storage::detail
