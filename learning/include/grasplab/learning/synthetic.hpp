// Seeded synthetic data for tests, benchmarks and evaluation without the
// simulator: coloured primitive shapes and composite objects, resting on a
// table in base_link, seen as single partial views from a camera placed
// like the PR2's head Kinect. Each view is ray-cast (only surfaces facing
// the camera and not occluded are seen), so the true object pose of every
// view is known and so is the true relative transform between two views:
//   target_to_base_true = pose_base_view * pose_target_view^-1.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/symmetry.hpp"

namespace grasplab::learning {

using Rgb = std::array<std::uint8_t, 3>;

struct Primitive {
  enum class Kind { kBox, kCylinder, kSphere };
  Kind kind = Kind::kBox;
  // box: full extents x, y, z (m); cylinder: (radius, unused, height) with
  // the axis along local z; sphere: (radius, unused, unused).
  Eigen::Vector3d size{0.1, 0.1, 0.1};
  Eigen::Isometry3d pose_in_object = Eigen::Isometry3d::Identity();
  Rgb colour{200, 200, 200};
  // optional per-face colours: box faces +x -x +y -y +z -z; cylinder side,
  // top, bottom. Missing entries use `colour`.
  std::vector<Rgb> face_colours;
};

struct SyntheticObject {
  std::string name;
  std::vector<Primitive> parts;
  // shape and colour symmetry in the object frame (ground truth judges
  // poses up to it): the can, bowl and bottle turn freely about z, the
  // phone and bone have a half-turn, the plain ball is fully symmetric
  ObjectSymmetry symmetry;
};

// Ten household-like objects of distinct shape and colour (box, can, ball,
// mug, bowl, L-bracket, bottle, bone, phone, hammer); sizes 5-25 cm.
std::vector<SyntheticObject> default_objects();
// Objects not in default_objects(), for "unknown" tests.
std::vector<SyntheticObject> unseen_objects();
// `count` objects: the defaults, then seeded random variations (sizes,
// colours) of them with names "<name>_v<k>".
std::vector<SyntheticObject> object_set(std::size_t count, std::uint64_t seed);

struct ViewParams {
  Eigen::Vector3d camera{0.05, 0.0, 1.45};  // head camera position in base_link (m)
  double spacing = 0.01;                    // point spacing on the object (m); 0.002-0.05
  double noise_sd = 0.0;                    // Gaussian position noise per axis (m)
  double table_z = 0.75;                    // table top height (m)
  double x_min = 0.55, x_max = 0.8, y_min = -0.25, y_max = 0.25;  // table area (m)
};

// A random resting pose of `object` on the table: uniform yaw about z and
// position in the table area; if `on_side`, the object first lies on a side
// (rotated 90 degrees about its x axis). The bottom touches table_z.
Eigen::Isometry3d random_table_pose(const SyntheticObject& object, const ViewParams& params,
                                    std::mt19937_64& rng, bool on_side = false);

struct SyntheticView {
  PointCloud cloud;  // base_link
  Eigen::Isometry3d object_to_base = Eigen::Isometry3d::Identity();
  std::string label;
};

// Ray-casts the object at the given pose from params.camera.
SyntheticView render_view(const SyntheticObject& object, const Eigen::Isometry3d& object_to_base,
                          const ViewParams& params, std::mt19937_64& rng);
// A view at a random table pose.
SyntheticView random_view(const SyntheticObject& object, const ViewParams& params,
                          std::mt19937_64& rng, bool on_side = false);

// Object-frame axis-aligned bounds of the object's parts (m).
Eigen::AlignedBox3d object_bounds(const SyntheticObject& object);

}  // namespace grasplab::learning
