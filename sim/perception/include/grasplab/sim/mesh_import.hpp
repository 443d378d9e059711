// Import of objects from mesh files (OBJ, PLY, STL, Collada via assimp) and
// from the small JSON object description format (docs/object-description.md).
//
// Frames and units: meshes come out in metres. Transform applied to every
// file vertex p: p' = R_rpy * R_up * (scale .* p), then (object description
// only) shifted so that the object frame origin is the bottom centre of the
// visual mesh's bounding box, z up = resting pose.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/sim/mesh.hpp"
#include "grasplab/sim/object_spec.hpp"

namespace grasplab::sim {

// Limits on imported files.
inline constexpr std::uintmax_t kMaxMeshFileBytes = 64ull << 20;  // 64 MiB
inline constexpr std::size_t kMaxMeshVertices = 2'000'000;
inline constexpr std::size_t kMaxMeshTriangles = 2'000'000;
inline constexpr int kMaxTextureSide = 4096;
inline constexpr std::size_t kMaxHullPoints = 100;  // per convex hull
inline constexpr std::size_t kMaxHullsPerObject = 64;

enum class UpAxis { kZ, kY };  // kY: the file's +y is up (rotated +90 deg about x)

struct MeshImportOptions {
  Vec3 scale{1, 1, 1};  // file units -> metres, per file axis, each > 0
  Vec3 rotation_rpy{0, 0,
                    0};  // radians, roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)), after the up-axis fix
  UpAxis up_axis = UpAxis::kZ;
  // Colour for untextured surfaces without vertex or material colours, and
  // override of material colours when set.
  std::optional<std::array<std::uint8_t, 3>> color;
  bool load_texture = true;  // read the diffuse texture image (jpg/png)
};

// Loads a mesh file into one Mesh (all sub-meshes merged; the first diffuse
// texture found is used; per-vertex colours from the file, else from the
// material's diffuse colour, else options.color, else light grey).
// Errors (field = the file path): "not_found", "io_error", "out_of_range"
// (file, vertex, triangle or texture size over the limits), "corrupt"
// (assimp cannot read it, or it has no triangles), "invalid_argument"
// (options: non-positive or non-finite scale, field "scale").
Result<Mesh> load_mesh(const std::filesystem::path& file, const MeshImportOptions& options);

// Like load_mesh but keeps each sub-mesh of the file separate (positions
// only, transformed the same way), e.g. the pieces of a V-HACD
// decomposition. At most kMaxHullsPerObject pieces (the largest kept).
Result<std::vector<std::vector<Vec3>>> load_mesh_pieces(const std::filesystem::path& file,
                                                        const MeshImportOptions& options);

// Reduces a point set to at most max_points points on its convex hull (the
// extreme points along evenly spread directions). Empty input -> empty.
std::vector<Vec3> reduce_hull_points(const std::vector<Vec3>& points,
                                     std::size_t max_points = kMaxHullPoints);

// Reads an object description file (JSON, <= 64 KiB):
//   {"name": "mug", "label": "mug", "visual": "mug.obj",
//    "collision": "mug_col.obj",          (optional; default: hull of visual)
//    "scale": 0.01 | [sx, sy, sz],        (optional, default 1)
//    "up_axis": "z" | "y",                (optional, default "z")
//    "rotation_rpy": [r, p, y],           (optional, radians)
//    "mass": 0.3,                         (kg, > 0, <= 100)
//    "friction": 0.8,                     (optional, 0..5, default 0.8)
//    "color": [r, g, b],                  (optional, 0..255)
//    "com_offset": [x, y, z],             (optional, metres, object frame)
//    "properties": ["slippery", ...],     (optional tags)
//    "symmetry": "none" | ...,            (optional, see the docs)
//    "resting": "upright"|"faces"|"free"} (optional, default "upright")
// Paths are relative to the description file. The result has one rigid part
// "body" with the visual mesh and one kConvexHull shape per collision piece.
// Errors name the file and the field: "not_found", "corrupt" (not JSON,
// field "json"), "invalid_argument" (unknown field, wrong type, value out of
// range, field = its name), and the errors of load_mesh (field "visual" or
// "collision").
Result<ObjectSpec> load_object_description(const std::filesystem::path& json_file);

}  // namespace grasplab::sim
