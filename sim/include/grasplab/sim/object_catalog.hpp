// The objects of the lab, generated in code so the project is
// self-contained: the paper's ten household objects (real-world sizes,
// distinct shapes and colours) and objects with non-visual properties.
#pragma once

#include <string_view>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/sim/object_spec.hpp"

namespace grasplab::sim {

// The paper's study set (Fig. 10): bowl, cup, book, dragon, duck, phone,
// truck (moving wheels), basket (handle, subdivided sections), bone, ball.
std::vector<ObjectSpec> default_objects();

// Objects whose difficulty a geometric planner cannot see:
//   bottle  slippery body, grippable neck        ("slippery")
//   hammer  heavy head, light handle             ("off_centre_mass")
//   toy     hat that comes off when pulled       ("detachable")
//   flower  blossom that breaks when squeezed    ("fragile")
// (the truck of the default set has "moving_parts").
std::vector<ObjectSpec> property_objects();

// Every generated object by name (default set first, then property objects).
std::vector<ObjectSpec> all_generated_objects();
Result<ObjectSpec> generated_object(std::string_view name);

// Object-frame extent of an object's collision shapes: min/max corners in
// metres (object frame, z up when resting).
struct ObjectExtent {
  Vec3 min, max;
};
ObjectExtent object_extent(const ObjectSpec& spec);

}  // namespace grasplab::sim
