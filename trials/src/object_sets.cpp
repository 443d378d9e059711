#include "grasplab/trials/object_sets.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/mesh_builder.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/sim/pr2_kinematics.hpp"

namespace grasplab::trials {
namespace {

using Iso = Eigen::Isometry3d;
using V3 = Eigen::Vector3d;
using sim::Rgb;

Iso at(double x, double y, double z) {
  Iso t = Iso::Identity();
  t.translation() = V3(x, y, z);
  return t;
}

sim::CollisionShape box_shape(const V3& half, const Iso& where, double friction) {
  sim::CollisionShape s;
  s.kind = sim::ShapeKind::kBox;
  s.half_extents = from_eigen(half);
  s.local = to_pose(where);
  s.friction = friction;
  return s;
}

sim::CollisionShape cylinder_shape(double r, double h, const Iso& where, double friction) {
  sim::CollisionShape s;
  s.kind = sim::ShapeKind::kCylinder;
  s.radius = r;
  s.height = h;
  s.local = to_pose(where);
  s.friction = friction;
  return s;
}

sim::ObjectSpec one_part(const std::string& name, const std::string& label, sim::PartSpec part) {
  sim::ObjectSpec o;
  o.name = name;
  o.label = label;
  part.name = name;
  o.parts.push_back(std::move(part));
  return o;
}

// A box whose opposite side faces match in colour looks the same after a
// half-turn about z; otherwise it has no symmetry (faces +x, -x, +y, -y).
ObjectSymmetry box_symmetry(const std::array<Rgb, 6>& faces) {
  if (faces[0] == faces[1] && faces[2] == faces[3]) return {SymmetryKind::kHalfTurn, {0, 0, 0}};
  return {};
}

// A box resting on its bottom face; faces +x, -x, +y, -y, +z, -z.
sim::ObjectSpec box_object(const std::string& name, const V3& size, double mass,
                           const std::array<Rgb, 6>& faces, double friction = 0.8) {
  sim::PartSpec p;
  p.mass = mass;
  const Iso where = at(0, 0, size.z() / 2);
  sim::append_box_faces(p.visual, size / 2, where, faces);
  p.shapes.push_back(box_shape(size / 2, where, friction));
  sim::ObjectSpec o = one_part(name, name, std::move(p));
  o.symmetry = box_symmetry(faces);
  return o;
}

// A standing cylinder with a band of a second colour round its middle.
sim::ObjectSpec can_object(const std::string& name, double radius, double height, double mass,
                           Rgb body, Rgb band, double friction = 0.8) {
  sim::PartSpec p;
  p.mass = mass;
  const double band_h = height * 0.4;
  const double rest = (height - band_h) / 2;
  sim::append_cylinder(p.visual, radius, rest, at(0, 0, rest / 2), body);
  sim::append_cylinder(p.visual, radius * 1.002, band_h, at(0, 0, rest + band_h / 2), band);
  sim::append_cylinder(p.visual, radius, rest, at(0, 0, height - rest / 2), body);
  p.shapes.push_back(cylinder_shape(radius, height, at(0, 0, height / 2), friction));
  // body and band are both round: any turn about the axis looks the same
  sim::ObjectSpec o = one_part(name, name, std::move(p));
  o.symmetry = {SymmetryKind::kVertical, {0, 0, 0}};
  return o;
}

sim::ObjectSpec sphere_object(const std::string& name, double radius, double mass, Rgb c,
                              Rgb stripe) {
  sim::PartSpec p;
  p.mass = mass;
  sim::append_sphere(p.visual, radius, at(0, 0, radius), c, 20, 2, stripe);
  sim::CollisionShape s;
  s.kind = sim::ShapeKind::kSphere;
  s.radius = radius;
  s.local = to_pose(at(0, 0, radius));
  s.friction = 1.0;
  p.shapes.push_back(s);
  return one_part(name, name, std::move(p));
}

std::vector<sim::ObjectSpec> new_primitives() {
  std::vector<sim::ObjectSpec> v;
  // cereal box 19 x 7 x 26 cm: red front, yellow sides
  const Rgb red{205, 40, 35}, yellow{235, 200, 50}, white{235, 235, 230};
  v.push_back(
      box_object("cereal_box", {0.19, 0.07, 0.26}, 0.45, {yellow, yellow, red, red, white, white}));
  v.push_back(can_object("soup_can", 0.033, 0.10, 0.35, {190, 30, 30}, white));
  v.push_back(sphere_object("tennis_ball", 0.033, 0.058, {200, 225, 60}, {235, 240, 220}));
  // soap bar 9 x 6 x 3 cm, pink
  const Rgb pink{240, 160, 190};
  v.push_back(
      box_object("soap", {0.09, 0.06, 0.03}, 0.12, {pink, pink, pink, pink, pink, pink}, 0.4));
  v.push_back(can_object("jar", 0.04, 0.12, 0.40, {150, 190, 210}, {90, 60, 40}));
  const Rgb navy{30, 60, 150}, zip{200, 200, 200};
  v.push_back(
      box_object("pencil_case", {0.20, 0.05, 0.04}, 0.15, {navy, navy, navy, navy, zip, navy}));
  const Rgb sponge_y{240, 220, 60}, scrub{40, 140, 60};
  v.push_back(box_object("sponge", {0.10, 0.07, 0.03}, 0.02,
                         {sponge_y, sponge_y, sponge_y, sponge_y, scrub, sponge_y}, 1.1));
  return v;
}

Rgb recolour(const std::uint8_t* c, int perm, double brightness) {
  static constexpr std::array<std::array<int, 3>, 6> kPerm{
      {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  Rgb out{};
  for (int k = 0; k < 3; ++k)
    out[k] = static_cast<std::uint8_t>(
        std::clamp(std::lround(c[kPerm[perm][k]] * brightness), 0L, 255L));
  return out;
}

Pose scale_pose(Pose p, double s) {
  p.position = {p.position.x * s, p.position.y * s, p.position.z * s};
  return p;
}

}  // namespace

Result<sim::ObjectSpec> variant_of(const sim::ObjectSpec& spec, const std::string& name,
                                   const std::string& label, double scale, int permutation,
                                   double brightness) {
  if (!(scale >= 0.3 && scale <= 3.0))
    return make_error("invalid_argument", "scale must be 0.3 .. 3", "scale");
  if (permutation < 0 || permutation > 5)
    return make_error("invalid_argument", "permutation must be 0 .. 5", "permutation");
  if (!(brightness >= 0.2 && brightness <= 2.0))
    return make_error("invalid_argument", "brightness must be 0.2 .. 2", "brightness");
  if (name.empty() || label.empty())
    return make_error("invalid_argument", "variant needs a name and a label", "name");
  sim::ObjectSpec v = spec;
  v.name = name;
  v.label = label;
  const double s = scale;
  // same symmetry (recolouring permutes every colour alike), centre scaled
  v.symmetry.centre = {v.symmetry.centre.x * s, v.symmetry.centre.y * s, v.symmetry.centre.z * s};
  for (sim::PartSpec& p : v.parts) {
    p.mass *= s * s * s;
    p.pose_in_object = scale_pose(p.pose_in_object, s);
    for (sim::CollisionShape& c : p.shapes) {
      c.half_extents = {c.half_extents.x * s, c.half_extents.y * s, c.half_extents.z * s};
      c.radius *= s;
      c.height *= s;
      for (Vec3& h : c.hull_points) h = {h.x * s, h.y * s, h.z * s};
      c.local = scale_pose(c.local, s);
    }
    for (float& x : p.visual.positions) x = static_cast<float>(x * s);
    for (std::size_t i = 0; i + 2 < p.visual.colors.size(); i += 3) {
      const Rgb c = recolour(&p.visual.colors[i], permutation, brightness);
      std::copy(c.begin(), c.end(), p.visual.colors.begin() + static_cast<std::ptrdiff_t>(i));
    }
    if (p.visual.texture) {
      auto t = std::make_shared<sim::Texture>(*p.visual.texture);
      for (std::size_t i = 0; i + 2 < t->rgb.size(); i += 3) {
        const Rgb c = recolour(&t->rgb[i], permutation, brightness);
        std::copy(c.begin(), c.end(), t->rgb.begin() + static_cast<std::ptrdiff_t>(i));
      }
      p.visual.texture = std::move(t);
    }
  }
  v.com = {v.com.x * s, v.com.y * s, v.com.z * s};
  return v;
}

std::vector<sim::ObjectSpec> ten_objects() {
  return sim::default_objects();
}

std::vector<sim::ObjectSpec> property_objects() {
  std::vector<sim::ObjectSpec> v = sim::property_objects();
  if (auto t = sim::generated_object("truck")) v.push_back(*t);
  return v;
}

std::vector<sim::ObjectSpec> twenty_nine_objects() {
  std::vector<sim::ObjectSpec> v = sim::all_generated_objects();
  for (sim::ObjectSpec& o : new_primitives()) v.push_back(std::move(o));
  struct Var {
    const char* base;
    const char* name;
    double scale;
    int perm;
    double bright;
  };
  // resized and recoloured catalog objects (permutations change the hue)
  static constexpr Var kVariants[] = {
      {"cup", "red_mug", 1.1, 5, 1.4},      {"bowl", "small_bowl", 0.75, 2, 1.2},
      {"book", "notebook", 0.8, 4, 1.0},    {"ball", "big_ball", 1.35, 0, 1.1},
      {"phone", "phablet", 1.15, 0, 2.0},   {"duck", "blue_duck", 1.25, 5, 1.0},
      {"bone", "small_bone", 0.75, 3, 1.0}, {"bottle", "small_bottle", 0.75, 4, 1.2},
  };
  for (const Var& k : kVariants) {
    Result<sim::ObjectSpec> base = sim::generated_object(k.base);
    if (!base) continue;
    Result<sim::ObjectSpec> var = variant_of(*base, k.name, k.name, k.scale, k.perm, k.bright);
    if (var) v.push_back(std::move(var.value()));
  }
  return v;
}

ObjectSymmetry symmetry_of(const std::string& name) {
  // built once: the sets generate meshes, and this is asked once per view
  static const std::map<std::string, ObjectSymmetry> kByName = [] {
    std::map<std::string, ObjectSymmetry> m;
    for (const auto& set : {twenty_nine_objects(), property_objects()})
      for (const sim::ObjectSpec& o : set) m.emplace(o.name, o.symmetry);
    return m;
  }();
  const auto it = kByName.find(name);
  return it != kByName.end() ? it->second : ObjectSymmetry{};
}

Result<sim::ObjectSpec> object_by_name(const std::string& name) {
  for (sim::ObjectSpec& o : twenty_nine_objects())
    if (o.name == name) return std::move(o);
  return make_error("not_found", "no object named '" + name + "'", "object");
}

std::optional<std::string> why_gripper_cannot_hold(const sim::ObjectSpec& spec) {
  if (spec.parts.size() != 1 || spec.parts[0].shapes.size() != 1) return std::nullopt;
  // resting poses keep the object's z vertical (upright, or flipped about x)
  const sim::ObjectExtent e = sim::object_extent(spec);
  const double sx = e.max.x - e.min.x, sy = e.max.y - e.min.y, sz = e.max.z - e.min.z;
  const double narrow = std::min(sx, sy);
  if (narrow <= sim::kGripperMaxOpening) return std::nullopt;
  auto cm = [](double m) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f", 100 * m);
    return std::string(b);
  };
  return spec.name + " (" + cm(std::max(sx, sy)) + " x " + cm(narrow) + " x " + cm(sz) +
         " cm, one rigid body) is wider than the gripper's " + cm(sim::kGripperMaxOpening) +
         " cm opening along both horizontal axes; its only narrow dimension (" + cm(sz) +
         " cm) is vertical with its lower face on the table, so a parallel-jaw grasp cannot "
         "close on it from above, from the side or across its thickness";
}

Result<sim::ObjectSpec> object_by_label(const std::string& label) {
  for (sim::ObjectSpec& o : twenty_nine_objects())
    if (o.label == label || o.name == label) return std::move(o);
  return make_error("not_found", "no object labelled '" + label + "'", "label");
}

}  // namespace grasplab::trials
