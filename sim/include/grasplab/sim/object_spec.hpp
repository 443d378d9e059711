// Description of a household object: its rigid parts, their collision
// shapes, visual meshes and the non-visual properties (friction per region,
// mass and centre of mass, detachable / fragile / moving parts) that a
// geometric planner cannot see but a person knows.
//
// Frames: each part has its own frame; `pose_in_object` places it in the
// object frame. The object frame's z axis is "up" when the object rests in
// its canonical pose. Units: metres, kilograms, newtons.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/symmetry.hpp"
#include "grasplab/sim/mesh.hpp"

namespace grasplab::sim {

enum class ShapeKind { kBox, kCylinder, kSphere, kConvexHull };

// One convex collision primitive in its part's frame.
struct CollisionShape {
  ShapeKind kind = ShapeKind::kBox;
  Vec3 half_extents;              // kBox
  double radius = 0;              // kCylinder (axis = local z), kSphere
  double height = 0;              // kCylinder, full length along z
  std::vector<Vec3> hull_points;  // kConvexHull, metres in part frame
  Pose local;                     // shape frame in the part frame
  double friction = 0.8;          // Coulomb coefficient of this region
};

// How a part hangs on the object's root part (parts[0]).
enum class PartJoint {
  kRigid,       // welded to the root: one rigid body
  kDetachable,  // held by a breakable weld: comes off when pulled harder than break_force
  kHinge,       // turns freely about hinge_axis (a truck's wheel)
};

struct PartSpec {
  std::string name;
  std::vector<CollisionShape> shapes;  // compound, in part frame
  Mesh visual;                         // in part frame
  double mass = 0.1;                   // kg
  Pose pose_in_object;                 // part frame in object frame
  PartJoint joint = PartJoint::kRigid;
  double break_force = 0;    // N; kDetachable: pull that tears it off
  Vec3 hinge_axis{0, 1, 0};  // kHinge: axis in part frame through its origin
  bool fragile = false;      // squeezing it with more than crush_force breaks it
  double crush_force = 0;    // N
};

// How an object may lie on the table when a scene asks for varied poses
// (EnvironmentConfig::varied_poses; docs/object-description.md).
enum class RestingMode {
  kUpright,  // only on its base (object frame z up), any yaw: a cup, a bowl
  kFaces,    // any stable pose found by drop tests, by its frequency: a box, a phone
  kFree,     // dropped from a random orientation and settled by physics each time
};

// "upright", "faces", "free".
inline const char* to_string(RestingMode m) {
  switch (m) {
    case RestingMode::kUpright:
      return "upright";
    case RestingMode::kFaces:
      return "faces";
    case RestingMode::kFree:
      return "free";
  }
  return "upright";
}

// The mode named by to_string's word; nullopt for anything else.
inline std::optional<RestingMode> parse_resting_mode(std::string_view s) {
  for (RestingMode m : {RestingMode::kUpright, RestingMode::kFaces, RestingMode::kFree})
    if (s == to_string(m)) return m;
  return std::nullopt;
}

struct ObjectSpec {
  std::string name;             // stable id, e.g. "cup"; unique in a scene
  std::string label;            // what a person would call it, e.g. "cup"
  std::vector<PartSpec> parts;  // parts[0] is the root
  // Centre of mass of the whole rigid root body, in object frame. When
  // has_com_override is false it is the mass-weighted centre of the shapes.
  bool has_com_override = false;
  Vec3 com;
  // Property tags for reports: "slippery", "off_centre_mass", "detachable",
  // "fragile", "moving_parts". Empty for plain objects.
  std::vector<std::string> properties;
  // The rotations that map the object onto itself in shape and colour
  // (object frame); ground truth judges recovered poses up to these only.
  // Default none: every pose is distinct.
  ObjectSymmetry symmetry;
  // How it may lie on the table in a scene with varied poses. The default
  // scene ignores it (every object upright, flat ones on either face).
  RestingMode resting = RestingMode::kUpright;
};

}  // namespace grasplab::sim
