// Off-screen rendering of the lab's cameras with OSMesa (software GL, no
// display): colour, metric depth and per-pixel object labels.
//
// Threading: a Renderer is used by one thread at a time (the environment's
// worker). Several Renderers may render on several threads at once; each
// call makes its own context current. Not copyable.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <Eigen/Geometry>

#include "grasplab/core/result.hpp"
#include "grasplab/sim/camera.hpp"
#include "grasplab/sim/mesh.hpp"

namespace grasplab::sim {

// One mesh instance to draw. `world_from_mesh` maps mesh coordinates
// (metres) into world / base_link. `label` is written to the label buffer
// (0 = background, so use 1..65535 for objects).
struct DrawItem {
  int mesh_id = -1;
  Eigen::Isometry3d world_from_mesh = Eigen::Isometry3d::Identity();
  std::uint16_t label = 0;
};

// Fixed lighting: one directional light plus ambient. Colour of a surface
// = albedo * (ambient + diffuse * max(0, n . -direction)), clamped to 1.
// Back faces are lit as if their normal were flipped.
struct Lighting {
  Eigen::Vector3d direction_world{0.3, 0.2, -1.0};  // direction light travels (need not be unit)
  float ambient = 0.45f;                            // 0..1
  float diffuse = 0.6f;                             // 0..1
  std::uint8_t background[3] = {200, 200, 200};     // light grey
};

struct RenderRequest {
  CameraIntrinsics intrinsics;  // width/height <= the Renderer's maximum
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();  // optical frame
  bool want_depth = true;
  bool want_labels = false;
  Lighting lighting;
};

struct RenderedView {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;  // width*height*3, rows top to bottom
  std::vector<float> depth_m;  // z along the optical axis (m), 0 = no surface; empty if not wanted
  std::vector<std::uint16_t> labels;  // 0 = background; empty if not wanted
};

class Renderer {
 public:
  // A renderer whose images are at most max_width x max_height (1..4096).
  // Errors: "invalid_argument" (sizes), "unavailable" (OSMesa context).
  static Result<std::unique_ptr<Renderer>> create(int max_width, int max_height);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Uploads a mesh once (vertex buffers, texture) and returns its id (>= 0),
  // or -1 when the mesh is empty or inconsistent (index out of range,
  // attribute arrays of the wrong size). Textured meshes need texcoords;
  // vertex colours modulate the texture (white when absent); normals are
  // computed when absent.
  int add_mesh(const Mesh& mesh);
  // Frees a mesh; unknown ids are ignored.
  void remove_mesh(int id);
  std::size_t mesh_count() const;

  // Renders the items seen from the request's camera into `out` (buffers are
  // reused across calls: no allocation once sized). Items with unknown mesh
  // ids or non-finite poses are skipped and counted in skipped_items().
  // Errors: "invalid_argument" (intrinsics invalid or larger than maximum,
  // field "intrinsics"), "unavailable" (GL failure).
  Status render(const RenderRequest& request, std::span<const DrawItem> items, RenderedView& out);

  // Timings of the last render() call in milliseconds: drawing (including
  // glFinish) and read-back of colour/depth/labels with conversion.
  double last_draw_ms() const;
  double last_readback_ms() const;
  std::uint64_t skipped_items() const;

 private:
  struct Impl;
  explicit Renderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace grasplab::sim
