// Small meshes the perception tests render: boxes, cylinders, quads.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>

#include <Eigen/Geometry>

#include "grasplab/sim/mesh.hpp"

namespace grasplab::sim::testing {

// Axis-aligned box centred on the mesh origin, flat-shaded, one colour.
inline Mesh make_box(double hx, double hy, double hz, std::uint8_t r, std::uint8_t g,
                     std::uint8_t b) {
  Mesh m;
  const float h[3] = {static_cast<float>(hx), static_cast<float>(hy), static_cast<float>(hz)};
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      const std::uint32_t base = static_cast<std::uint32_t>(m.vertex_count());
      const float cu[4] = {-1, 1, 1, -1}, cv[4] = {-1, -1, 1, 1};
      for (int k = 0; k < 4; ++k) {
        float p[3], n[3] = {0, 0, 0};
        p[axis] = sign * h[axis];
        p[u] = cu[k] * h[u];
        p[v] = cv[k] * h[v];
        n[axis] = static_cast<float>(sign);
        m.positions.insert(m.positions.end(), p, p + 3);
        m.normals.insert(m.normals.end(), n, n + 3);
        m.colors.insert(m.colors.end(), {r, g, b});
      }
      // counter-clockwise seen from outside
      if (sign > 0)
        m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
      else
        m.indices.insert(m.indices.end(), {base, base + 2, base + 1, base, base + 3, base + 2});
    }
  }
  return m;
}

// Upright cylinder (axis z) from z = 0 to z = height, with caps.
inline Mesh make_cylinder(double radius, double height, std::uint8_t r, std::uint8_t g,
                          std::uint8_t b, int segments = 48) {
  Mesh m;
  for (int i = 0; i <= segments; ++i) {
    const double a = 2 * M_PI * i / segments;
    const float c = static_cast<float>(std::cos(a)), s = static_cast<float>(std::sin(a));
    for (int top = 0; top < 2; ++top) {
      m.positions.insert(m.positions.end(),
                         {static_cast<float>(radius) * c, static_cast<float>(radius) * s,
                          top ? static_cast<float>(height) : 0.0f});
      m.normals.insert(m.normals.end(), {c, s, 0.0f});
      m.colors.insert(m.colors.end(), {r, g, b});
    }
  }
  for (int i = 0; i < segments; ++i) {
    const std::uint32_t a = 2 * i, bb = 2 * i + 1, c = 2 * i + 2, d = 2 * i + 3;
    m.indices.insert(m.indices.end(), {a, c, d, a, d, bb});
  }
  for (int top = 0; top < 2; ++top) {
    const std::uint32_t centre = static_cast<std::uint32_t>(m.vertex_count());
    const float z = top ? static_cast<float>(height) : 0.0f, nz = top ? 1.0f : -1.0f;
    m.positions.insert(m.positions.end(), {0, 0, z});
    m.normals.insert(m.normals.end(), {0, 0, nz});
    m.colors.insert(m.colors.end(), {r, g, b});
    for (int i = 0; i <= segments; ++i) {
      const double a = 2 * M_PI * i / segments;
      m.positions.insert(m.positions.end(), {static_cast<float>(radius * std::cos(a)),
                                             static_cast<float>(radius * std::sin(a)), z});
      m.normals.insert(m.normals.end(), {0, 0, nz});
      m.colors.insert(m.colors.end(), {r, g, b});
    }
    for (int i = 0; i < segments; ++i) {
      const std::uint32_t p = centre + 1 + i, q = centre + 2 + i;
      if (top)
        m.indices.insert(m.indices.end(), {centre, p, q});
      else
        m.indices.insert(m.indices.end(), {centre, q, p});
    }
  }
  return m;
}

// A square in the mesh's x-y plane (normal +z), side `size`, textured with
// a 2x2 checker of four colours: texture top-left red, top-right green,
// bottom-left blue, bottom-right yellow (v = 0 is the bottom row).
inline Mesh make_checker_quad(double size) {
  auto tex = std::make_shared<Texture>();
  tex->width = 64;
  tex->height = 64;
  tex->rgb.resize(64 * 64 * 3);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      std::uint8_t c[3];
      const bool top = y < 32, left = x < 32;
      if (top && left) {
        c[0] = 255;
        c[1] = 0;
        c[2] = 0;
      } else if (top) {
        c[0] = 0;
        c[1] = 255;
        c[2] = 0;
      } else if (left) {
        c[0] = 0;
        c[1] = 0;
        c[2] = 255;
      } else {
        c[0] = 255;
        c[1] = 255;
        c[2] = 0;
      }
      for (int k = 0; k < 3; ++k) tex->rgb[(y * 64 + x) * 3 + k] = c[k];
    }
  Mesh m;
  const float h = static_cast<float>(size / 2);
  m.positions = {-h, -h, 0, h, -h, 0, h, h, 0, -h, h, 0};
  m.normals = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
  m.colors = {255, 255, 255, 255, 255, 255, 255, 255, 255, 255, 255, 255};
  m.texcoords = {0, 0, 1, 0, 1, 1, 0, 1};
  m.indices = {0, 1, 2, 0, 2, 3};
  m.texture = tex;
  return m;
}

inline Eigen::Isometry3d translation(double x, double y, double z) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

}  // namespace grasplab::sim::testing
