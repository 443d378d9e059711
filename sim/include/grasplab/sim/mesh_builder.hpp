// Procedural meshes for the generated objects, the table and the robot.
// Every builder appends to a Mesh in the given frame (metres) with one
// vertex colour, so several primitives make one multi-coloured mesh.
#pragma once

#include <array>
#include <cstdint>

#include <Eigen/Geometry>

#include "grasplab/sim/mesh.hpp"

namespace grasplab::sim {

using Rgb = std::array<std::uint8_t, 3>;

// Box with the given half extents, centred on `frame`'s origin.
void append_box(Mesh& m, const Eigen::Vector3d& half, const Eigen::Isometry3d& frame, Rgb c);
// Box whose six faces have their own colours: order +x, -x, +y, -y, +z, -z.
void append_box_faces(Mesh& m, const Eigen::Vector3d& half, const Eigen::Isometry3d& frame,
                      const std::array<Rgb, 6>& c);
// Closed cylinder along the frame's z axis, centred on its origin.
void append_cylinder(Mesh& m, double radius, double height, const Eigen::Isometry3d& frame,
                     Rgb c, int segments = 24);
// UV sphere centred on the origin; `stripes` alternates two colours in bands
// of longitude (0 = one colour).
void append_sphere(Mesh& m, double radius, const Eigen::Isometry3d& frame, Rgb c,
                   int segments = 20, int stripes = 0, Rgb c2 = {0, 0, 0});
// Ellipsoid (scaled sphere) with semi-axes (a, b, c).
void append_ellipsoid(Mesh& m, const Eigen::Vector3d& semi, const Eigen::Isometry3d& frame,
                      Rgb c, int segments = 20);
// Open bowl-like surface of revolution about z: profile radius r(t) at
// height h(t) for t in [0, 1], given as samples (both walls if thickness > 0).
void append_revolved(Mesh& m, const std::vector<std::array<double, 2>>& profile_rz,
                     const Eigen::Isometry3d& frame, Rgb c, int segments = 32);

// Recomputes nothing; builders write flat-shaded normals themselves.
}  // namespace grasplab::sim
