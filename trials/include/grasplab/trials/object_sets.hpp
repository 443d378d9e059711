// Object sets of the simulated evaluations.
//
//   ten_objects()         the paper's ten study objects (sim::default_objects)
//   twenty_nine_objects() the larger set for holdout with swap (the paper
//                         used 29 objects): the 14 generated catalog objects
//                         (10 default + bottle, hammer, toy, flower) plus 15
//                         procedural household objects and variants: 7 new
//                         primitives (cereal box, soup can, tennis ball, soap
//                         bar, jar, pencil case, sponge) and 8 resized and
//                         recoloured catalog objects (large red mug, small
//                         blue bowl, thin red notebook, big orange ball,
//                         white phablet, big blue duck, small pink bone,
//                         short green bottle). Every object has a distinct
//                         name and label; sizes are real-world (metres).
//                         Every object fits the PR2 gripper's 9 cm opening
//                         one way as it rests (the board book: 7.5 cm across;
//                         why_gripper_cannot_hold finds no reason for any).
//   property_objects()    the objects whose grasp success depends on
//                         non-visual properties (bottle: slippery body,
//                         hammer: off-centre mass, toy: detachable hat,
//                         flower: fragile blossom) plus the truck (wheels).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/sim/object_spec.hpp"

namespace grasplab::trials {

std::vector<sim::ObjectSpec> ten_objects();
std::vector<sim::ObjectSpec> twenty_nine_objects();
std::vector<sim::ObjectSpec> property_objects();

// An object of any set by name (ten, twenty-nine, property). Errors:
// not_found naming the object.
Result<sim::ObjectSpec> object_by_name(const std::string& name);
// The declared symmetry of the object of any set named `name` (shape and
// colour, sim::ObjectSpec::symmetry); none for an unknown name, so an
// object we cannot look up is judged strictly.
ObjectSymmetry symmetry_of(const std::string& name);
// The object whose label (or name) is `label`; not_found when none.
Result<sim::ObjectSpec> object_by_label(const std::string& label);

// Why the PR2 gripper cannot hold `spec` as it rests on the table, or empty
// when this check finds no such reason. Decided only for objects made of one
// convex collision shape (one part, one shape): if it is wider than the
// gripper's full opening (sim::kGripperMaxOpening, 0.09 m) along both
// horizontal axes of its resting pose, the fingers cannot straddle it from
// above or from the side, and closing across its vertical thickness would put
// a finger through the table. A 24 x 12 x 4 cm picture book lying on a cover
// is such an object (tests/trials/ungraspable_test.cpp); no object of the
// sets is. Text in words with the widths in cm.
std::optional<std::string> why_gripper_cannot_hold(const sim::ObjectSpec& spec);

// A copy of `spec` scaled uniformly by `scale` (0.3 .. 3: shapes, meshes,
// part poses, centre of mass; masses by scale^3) whose colours have their
// channels permuted (`permutation` 0..5: 0 keeps RGB) and are multiplied by
// `brightness` (0.2 .. 2, clamped to 255). Errors: invalid_argument naming
// the parameter.
Result<sim::ObjectSpec> variant_of(const sim::ObjectSpec& spec, const std::string& name,
                                   const std::string& label, double scale, int permutation,
                                   double brightness = 1.0);

}  // namespace grasplab::trials
