// Triangle meshes as the renderer and the scene share them. Positions are in
// metres in the mesh's own frame (the frame of the part that carries it).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

namespace grasplab::sim {

// An RGB texture, rows stored top to bottom; texture coordinate v = 0 is the
// bottom row (OpenGL convention).
struct Texture {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;  // width * height * 3
};

struct Mesh {
  std::vector<float> positions;        // x, y, z per vertex (metres)
  std::vector<float> normals;          // unit x, y, z per vertex
  std::vector<std::uint8_t> colors;    // r, g, b per vertex (modulates the texture)
  std::vector<float> texcoords;        // u, v per vertex; empty when untextured
  std::vector<std::uint32_t> indices;  // three per triangle, counter-clockwise front
  std::shared_ptr<const Texture> texture;  // null when untextured

  std::size_t vertex_count() const { return positions.size() / 3; }
  std::size_t triangle_count() const { return indices.size() / 3; }
  bool empty() const { return indices.empty(); }
};

}  // namespace grasplab::sim
