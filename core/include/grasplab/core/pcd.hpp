// PCD (Point Cloud Data, PCL's file format v0.7) without a PCL dependency:
// the export format of demonstrations and models, readable by PCL's tools.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab {

// Limits of decode_pcd.
inline constexpr std::size_t kMaxPcdHeaderBytes = 64 * 1024;
inline constexpr std::size_t kMaxPcdFields = 64;

// Encodes an unorganised cloud (HEIGHT 1) as binary PCD with fields
// `x y z rgb` (float32 metres; rgb = PCL's packed-float convention, the
// uint32 0x00RRGGBB reinterpreted as float32) and, when labels is given
// (labels->size() must equal cloud.size(), else the labels are ignored),
// `label` (uint32). The cloud's frame is kept in a header comment
// "# frame <name>" that decode_pcd reads back (PCL ignores it).
std::string encode_pcd_binary(const PointCloud& cloud,
                              const std::vector<std::uint32_t>* labels = nullptr);

// Decodes a PCD file (DATA ascii, binary or binary_compressed). Needs
// fields x, y, z (F, size 4 or 8); reads rgb or rgba (size 4, any type:
// raw bits, PCL's packed convention) and label when present, skips other
// fields. Points with a non-finite coordinate (PCL's "invalid" points) are
// dropped. Frame from a "# frame <name>" comment, else base_link.
// Errors: corrupt (malformed header/data, sizes that disagree),
// out_of_range (more than kMaxCloudPoints points, header too long).
Result<PointCloud> decode_pcd(std::string_view data);
Result<PointCloud> decode_pcd(std::string_view data, std::vector<std::uint32_t>* labels);

}  // namespace grasplab
