#include "grasplab/sim/mesh_builder.hpp"

#include <cmath>

namespace grasplab::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::uint32_t add_vertex(Mesh& m, const Eigen::Vector3d& p, const Eigen::Vector3d& n, Rgb c) {
  const std::uint32_t index = static_cast<std::uint32_t>(m.vertex_count());
  m.positions.insert(m.positions.end(), {float(p.x()), float(p.y()), float(p.z())});
  const Eigen::Vector3d u = n.normalized();
  m.normals.insert(m.normals.end(), {float(u.x()), float(u.y()), float(u.z())});
  m.colors.insert(m.colors.end(), {c[0], c[1], c[2]});
  return index;
}

void add_quad(Mesh& m, const Eigen::Isometry3d& f, const std::array<Eigen::Vector3d, 4>& p,
              const Eigen::Vector3d& n, Rgb c) {
  const Eigen::Vector3d wn = f.linear() * n;
  std::uint32_t i[4];
  for (int k = 0; k < 4; ++k) i[k] = add_vertex(m, f * p[k], wn, c);
  m.indices.insert(m.indices.end(), {i[0], i[1], i[2], i[0], i[2], i[3]});
}

}  // namespace

void append_box_faces(Mesh& m, const Eigen::Vector3d& h, const Eigen::Isometry3d& f,
                      const std::array<Rgb, 6>& c) {
  using V = Eigen::Vector3d;
  const double x = h.x(), y = h.y(), z = h.z();
  add_quad(m, f, {V(x, -y, -z), V(x, y, -z), V(x, y, z), V(x, -y, z)}, V(1, 0, 0), c[0]);
  add_quad(m, f, {V(-x, y, -z), V(-x, -y, -z), V(-x, -y, z), V(-x, y, z)}, V(-1, 0, 0), c[1]);
  add_quad(m, f, {V(x, y, -z), V(-x, y, -z), V(-x, y, z), V(x, y, z)}, V(0, 1, 0), c[2]);
  add_quad(m, f, {V(-x, -y, -z), V(x, -y, -z), V(x, -y, z), V(-x, -y, z)}, V(0, -1, 0), c[3]);
  add_quad(m, f, {V(-x, -y, z), V(x, -y, z), V(x, y, z), V(-x, y, z)}, V(0, 0, 1), c[4]);
  add_quad(m, f, {V(-x, y, -z), V(x, y, -z), V(x, -y, -z), V(-x, -y, -z)}, V(0, 0, -1), c[5]);
}

void append_box(Mesh& m, const Eigen::Vector3d& half, const Eigen::Isometry3d& frame, Rgb c) {
  append_box_faces(m, half, frame, {c, c, c, c, c, c});
}

void append_cylinder(Mesh& m, double r, double height, const Eigen::Isometry3d& f, Rgb c,
                     int seg) {
  const double hz = height / 2;
  const Eigen::Vector3d up = f.linear() * Eigen::Vector3d::UnitZ();
  const std::uint32_t top_c = add_vertex(m, f * Eigen::Vector3d(0, 0, hz), up, c);
  const std::uint32_t bot_c = add_vertex(m, f * Eigen::Vector3d(0, 0, -hz), -up, c);
  for (int i = 0; i < seg; ++i) {
    const double a0 = 2 * kPi * i / seg, a1 = 2 * kPi * (i + 1) / seg;
    const Eigen::Vector3d p0(r * std::cos(a0), r * std::sin(a0), 0);
    const Eigen::Vector3d p1(r * std::cos(a1), r * std::sin(a1), 0);
    const Eigen::Vector3d z(0, 0, hz);
    // side (smooth normals)
    const std::uint32_t s0 = add_vertex(m, f * (p0 - z), f.linear() * p0, c);
    const std::uint32_t s1 = add_vertex(m, f * (p1 - z), f.linear() * p1, c);
    const std::uint32_t s2 = add_vertex(m, f * (p1 + z), f.linear() * p1, c);
    const std::uint32_t s3 = add_vertex(m, f * (p0 + z), f.linear() * p0, c);
    m.indices.insert(m.indices.end(), {s0, s1, s2, s0, s2, s3});
    // caps
    const std::uint32_t t0 = add_vertex(m, f * (p0 + z), up, c);
    const std::uint32_t t1 = add_vertex(m, f * (p1 + z), up, c);
    m.indices.insert(m.indices.end(), {top_c, t0, t1});
    const std::uint32_t b0 = add_vertex(m, f * (p0 - z), -up, c);
    const std::uint32_t b1 = add_vertex(m, f * (p1 - z), -up, c);
    m.indices.insert(m.indices.end(), {bot_c, b1, b0});
  }
}

void append_ellipsoid(Mesh& m, const Eigen::Vector3d& semi, const Eigen::Isometry3d& f, Rgb c,
                      int seg) {
  const int rings = seg / 2;
  const std::uint32_t base = static_cast<std::uint32_t>(m.vertex_count());
  for (int i = 0; i <= rings; ++i) {
    const double th = kPi * i / rings;
    for (int j = 0; j <= seg; ++j) {
      const double ph = 2 * kPi * j / seg;
      const Eigen::Vector3d u(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph),
                              std::cos(th));
      const Eigen::Vector3d p = u.cwiseProduct(semi);
      const Eigen::Vector3d n = u.cwiseQuotient(semi);
      add_vertex(m, f * p, f.linear() * n, c);
    }
  }
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < seg; ++j) {
      const std::uint32_t a = base + i * (seg + 1) + j, b = a + seg + 1;
      m.indices.insert(m.indices.end(), {a, b, a + 1, a + 1, b, b + 1});
    }
}

void append_sphere(Mesh& m, double r, const Eigen::Isometry3d& f, Rgb c, int seg, int stripes,
                   Rgb c2) {
  if (stripes <= 0) {
    append_ellipsoid(m, Eigen::Vector3d(r, r, r), f, c, seg);
    return;
  }
  // striped: build per-band so each band has its own colour
  const int rings = seg / 2;
  for (int j = 0; j < seg; ++j) {
    const Rgb col = ((j * stripes) / seg) % 2 == 0 ? c : c2;
    for (int i = 0; i < rings; ++i) {
      const double th0 = kPi * i / rings, th1 = kPi * (i + 1) / rings;
      const double ph0 = 2 * kPi * j / seg, ph1 = 2 * kPi * (j + 1) / seg;
      auto pt = [&](double th, double ph) {
        return Eigen::Vector3d(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph),
                               std::cos(th));
      };
      const Eigen::Vector3d u[4] = {pt(th0, ph0), pt(th1, ph0), pt(th1, ph1), pt(th0, ph1)};
      std::uint32_t idx[4];
      for (int k = 0; k < 4; ++k) idx[k] = add_vertex(m, f * (r * u[k]), f.linear() * u[k], col);
      m.indices.insert(m.indices.end(), {idx[0], idx[1], idx[2], idx[0], idx[2], idx[3]});
    }
  }
}

void append_revolved(Mesh& m, const std::vector<std::array<double, 2>>& prof,
                     const Eigen::Isometry3d& f, Rgb c, int seg) {
  if (prof.size() < 2) return;
  const std::uint32_t base = static_cast<std::uint32_t>(m.vertex_count());
  const int n = static_cast<int>(prof.size());
  for (int i = 0; i < n; ++i) {
    // normal of the profile polyline at sample i (perpendicular in r-z plane)
    const int a = std::max(0, i - 1), b = std::min(n - 1, i + 1);
    const double dr = prof[b][0] - prof[a][0], dz = prof[b][1] - prof[a][1];
    for (int j = 0; j <= seg; ++j) {
      const double ph = 2 * kPi * j / seg;
      const Eigen::Vector3d p(prof[i][0] * std::cos(ph), prof[i][0] * std::sin(ph), prof[i][1]);
      const Eigen::Vector3d nrm(dz * std::cos(ph), dz * std::sin(ph), -dr);
      add_vertex(m, f * p, f.linear() * (nrm.norm() > 0 ? nrm : Eigen::Vector3d::UnitZ()), c);
    }
  }
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j < seg; ++j) {
      const std::uint32_t a = base + i * (seg + 1) + j, b = a + seg + 1;
      // both windings: revolved shells are seen from inside and outside
      m.indices.insert(m.indices.end(), {a, a + 1, b, a + 1, b + 1, b, a, b, a + 1, a + 1, b, b + 1});
    }
}

}  // namespace grasplab::sim
