// The rotational symmetry of an object, in shape AND colour: the rotations
// that map the object onto itself as a camera sees it. A plain can turned
// about its axis looks the same; a striped ball, a book with a coloured
// spine or a mug with a handle does not, whatever its outline.
//
// Ground truth judges a recovered pose up to this symmetry only (a half-turn
// of a plain box is the same pose; a half-turn of a truck is wrong), so each
// object declares it (sim::ObjectSpec::symmetry, the "symmetry" field of an
// object description).
#pragma once

#include <cstdio>
#include <optional>
#include <string>
#include <string_view>

#include "grasplab/core/geometry.hpp"

namespace grasplab {

enum class SymmetryKind {
  kNone,      // only the identity: every pose is distinct
  kVertical,  // any turn about the object's z axis (a plain can, a bowl)
  kHalfTurn,  // a half-turn about the object's z axis (a plain box, a phone)
  kFull,      // any rotation about a point (a plain ball)
};

struct ObjectSymmetry {
  SymmetryKind kind = SymmetryKind::kNone;
  // Object frame, metres: a point on the symmetry axis (kVertical,
  // kHalfTurn: the axis is parallel to the object's z axis through this
  // point) or the centre of rotation (kFull). Unused for kNone.
  Vec3 centre;
};

// "none", "vertical", "half_turn", "full".
inline const char* to_string(SymmetryKind k) {
  switch (k) {
    case SymmetryKind::kNone:
      return "none";
    case SymmetryKind::kVertical:
      return "vertical";
    case SymmetryKind::kHalfTurn:
      return "half_turn";
    case SymmetryKind::kFull:
      return "full";
  }
  return "none";
}

// The kind named by to_string's word; nullopt for anything else.
inline std::optional<SymmetryKind> parse_symmetry_kind(std::string_view s) {
  for (SymmetryKind k :
       {SymmetryKind::kNone, SymmetryKind::kVertical, SymmetryKind::kHalfTurn, SymmetryKind::kFull})
    if (s == to_string(k)) return k;
  return std::nullopt;
}

// "half_turn about z through (0.000, 0.000, 0.018) m" and the like.
inline std::string describe(const ObjectSymmetry& s) {
  char at[96];
  std::snprintf(at, sizeof at, "(%.3f, %.3f, %.3f) m", s.centre.x, s.centre.y, s.centre.z);
  switch (s.kind) {
    case SymmetryKind::kNone:
      return "none";
    case SymmetryKind::kVertical:
      return std::string("vertical (any turn about z through ") + at + ")";
    case SymmetryKind::kHalfTurn:
      return std::string("half_turn (180 deg about z through ") + at + ")";
    case SymmetryKind::kFull:
      return std::string("full (any rotation about ") + at + ")";
  }
  return "none";
}

}  // namespace grasplab
