// A seeded table-top scene for segmentation tests and the frame-pipeline
// benchmark: a table, a floor and N boxes / cylinders resting on the table,
// seen by a head camera placed like the PR2's Kinect.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "grasplab/sim/renderer.hpp"
#include "test_shapes.hpp"

namespace grasplab::sim::testing {

inline constexpr double kTableTopZ = 0.72;  // metres, base_link
inline constexpr std::uint16_t kTableLabel = 100;

struct TabletopScene {
  std::vector<DrawItem> items;
  std::vector<std::uint16_t> object_labels;                  // 1..N
  Eigen::Isometry3d camera = Eigen::Isometry3d::Identity();  // optical frame in base_link
};

// Builds the scene into `r` (meshes are added to it). Objects stand on the
// table top at random yaw and positions at least 4 cm apart.
inline TabletopScene make_tabletop_scene(Renderer& r, int n_objects, std::uint32_t seed) {
  TabletopScene s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0, 1);
  const int table = r.add_mesh(make_box(0.4, 0.75, 0.02, 140, 100, 60));
  const int floor = r.add_mesh(make_box(3, 3, 0.01, 90, 90, 90));
  s.items.push_back({table, translation(0.9, 0, kTableTopZ - 0.02), kTableLabel});
  s.items.push_back({floor, translation(1.0, 0, -0.01), 0});
  struct Placed {
    double x, y, r;
  };
  std::vector<Placed> placed;
  for (int i = 0; i < n_objects; ++i) {
    const std::uint8_t cr = static_cast<std::uint8_t>(40 + 200 * uni(rng));
    const std::uint8_t cg = static_cast<std::uint8_t>(40 + 200 * uni(rng));
    const std::uint8_t cb = static_cast<std::uint8_t>(40 + 200 * uni(rng));
    const bool cylinder = i % 2 == 1;
    double radius = 0, height = 0;
    int mesh = -1;
    if (cylinder) {
      radius = 0.025 + 0.025 * uni(rng);
      height = 0.05 + 0.12 * uni(rng);
      mesh = r.add_mesh(make_cylinder(radius, height, cr, cg, cb));
    } else {
      const double hx = 0.02 + 0.035 * uni(rng), hy = 0.02 + 0.035 * uni(rng);
      height = 0.04 + 0.12 * uni(rng);
      radius = std::hypot(hx, hy);
      mesh = r.add_mesh(make_box(hx, hy, height / 2, cr, cg, cb));
    }
    // rejection sampling of a free spot on the table (x 0.6..1.2, y -0.55..0.55)
    double x = 0, y = 0;
    for (int attempt = 0; attempt < 1000; ++attempt) {
      x = 0.6 + 0.6 * uni(rng);
      y = -0.55 + 1.1 * uni(rng);
      bool free = true;
      for (const Placed& p : placed)
        if (std::hypot(p.x - x, p.y - y) < p.r + radius + 0.04) free = false;
      if (free) break;
    }
    placed.push_back({x, y, radius});
    Eigen::Isometry3d pose = translation(x, y, kTableTopZ + (cylinder ? 0.0 : height / 2));
    pose.linear() =
        Eigen::AngleAxisd(2 * M_PI * uni(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const std::uint16_t label = static_cast<std::uint16_t>(i + 1);
    s.items.push_back({mesh, pose, label});
    s.object_labels.push_back(label);
  }
  // the head Kinect: above the base, looking down at the table
  s.camera = look_at({0.05, 0.0, 1.45}, {0.9, 0.0, kTableTopZ});
  return s;
}

}  // namespace grasplab::sim::testing
