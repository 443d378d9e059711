#include "grasplab/sim/object_catalog.hpp"

#include <algorithm>
#include <cmath>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/mesh_builder.hpp"

namespace grasplab::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
using V3 = Eigen::Vector3d;
using Iso = Eigen::Isometry3d;

Iso at(double x, double y, double z) {
  Iso t = Iso::Identity();
  t.translation() = V3(x, y, z);
  return t;
}
Iso at_rot(double x, double y, double z, const V3& axis, double angle) {
  Iso t = at(x, y, z);
  t.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  return t;
}

// Adds matching collision shapes and visual geometry to one part.
class PartBuilder {
 public:
  explicit PartBuilder(std::string name, double mass) {
    part_.name = std::move(name);
    part_.mass = mass;
  }
  PartBuilder& box(const V3& half, const Iso& where, Rgb c, double friction = 0.8,
                   bool collide = true) {
    append_box(part_.visual, half, where, c);
    if (collide) {
      CollisionShape s;
      s.kind = ShapeKind::kBox;
      s.half_extents = from_eigen(half);
      s.local = to_pose(where);
      s.friction = friction;
      part_.shapes.push_back(s);
    }
    return *this;
  }
  PartBuilder& box_faces(const V3& half, const Iso& where, const std::array<Rgb, 6>& c,
                         double friction = 0.8) {
    append_box_faces(part_.visual, half, where, c);
    CollisionShape s;
    s.kind = ShapeKind::kBox;
    s.half_extents = from_eigen(half);
    s.local = to_pose(where);
    s.friction = friction;
    part_.shapes.push_back(s);
    return *this;
  }
  PartBuilder& cylinder(double r, double h, const Iso& where, Rgb c, double friction = 0.8) {
    append_cylinder(part_.visual, r, h, where, c);
    CollisionShape s;
    s.kind = ShapeKind::kCylinder;
    s.radius = r;
    s.height = h;
    s.local = to_pose(where);
    s.friction = friction;
    part_.shapes.push_back(s);
    return *this;
  }
  PartBuilder& sphere(double r, const Iso& where, Rgb c, double friction = 0.8, int stripes = 0,
                      Rgb c2 = {0, 0, 0}) {
    append_sphere(part_.visual, r, where, c, 20, stripes, c2);
    CollisionShape s;
    s.kind = ShapeKind::kSphere;
    s.radius = r;
    s.local = to_pose(where);
    s.friction = friction;
    part_.shapes.push_back(s);
    return *this;
  }
  // flat: the share of the lower half cut off to give a flat base (0 = none).
  PartBuilder& ellipsoid(const V3& semi, const Iso& where, Rgb c, double friction = 0.8,
                         double flat = 0.0) {
    append_ellipsoid(part_.visual, semi, where, c, 16);
    CollisionShape s;
    s.kind = ShapeKind::kConvexHull;
    s.friction = friction;
    // hull from a coarse sampling of the ellipsoid surface
    for (int i = 0; i <= 6; ++i)
      for (int j = 0; j < 10; ++j) {
        const double th = kPi * i / 6, ph = 2 * kPi * j / 10;
        V3 p(semi.x() * std::sin(th) * std::cos(ph), semi.y() * std::sin(th) * std::sin(ph),
             semi.z() * std::cos(th));
        p.z() = std::max(p.z(), -semi.z() * (1.0 - flat));
        s.hull_points.push_back(from_eigen(V3(where * p)));
        if (i == 0 || i == 6) break;
      }
    part_.shapes.push_back(s);
    return *this;
  }
  // A thin-walled open container about z: base disk + `n` wall slabs.
  PartBuilder& shell(double base_r, double rim_r, double height, double wall, Rgb c, int n,
                     double friction = 0.8) {
    // a solid foot: the inner floor sits 1.6 cm above the table, as on real
    // bowls and mugs (and above the segmentation's table band); the wall
    // rises from the foot's rim to the open rim
    const double foot = 0.016;
    std::vector<std::array<double, 2>> prof;
    for (int i = 0; i <= 8; ++i) {
      const double t = i / 8.0;
      prof.push_back({base_r + (rim_r - base_r) * std::sqrt(t), foot + (height - foot) * t});
    }
    append_revolved(part_.visual, prof, Iso::Identity(), c);
    append_cylinder(part_.visual, base_r, foot, at(0, 0, foot / 2), c);
    CollisionShape base;
    base.kind = ShapeKind::kCylinder;
    base.radius = base_r;
    base.height = foot;
    base.local = to_pose(at(0, 0, foot / 2));
    base.friction = friction;
    part_.shapes.push_back(base);
    const double mid_r = 0.5 * (base_r + rim_r);
    const double slope = std::atan2(rim_r - base_r, height);
    const double len = std::hypot(rim_r - base_r, height);
    const double chord = 2 * mid_r * std::sin(kPi / n) * 1.15;
    for (int k = 0; k < n; ++k) {
      const double a = 2 * kPi * k / n;
      Iso w = at_rot(mid_r * std::cos(a), mid_r * std::sin(a), height / 2, V3::UnitZ(), a);
      w.rotate(Eigen::AngleAxisd(-slope, V3::UnitY()));  // lean outwards
      CollisionShape s;
      s.kind = ShapeKind::kBox;
      s.half_extents = {wall / 2, chord / 2, len / 2};
      s.local = to_pose(w);
      s.friction = friction;
      part_.shapes.push_back(s);
    }
    return *this;
  }
  PartBuilder& joint(PartJoint j, const Iso& pose_in_object) {
    part_.joint = j;
    part_.pose_in_object = to_pose(pose_in_object);
    return *this;
  }
  PartSpec& spec() { return part_; }
  PartSpec take() { return std::move(part_); }

 private:
  PartSpec part_;
};

// How each generated object may lie in a scene with varied poses: open
// containers and the figures with breakable parts stand upright, the ball
// rolls anywhere, the rest lie on whatever stable face a drop finds.
RestingMode declared_resting(const std::string& name) {
  if (name == "bowl" || name == "cup" || name == "basket" || name == "toy" || name == "flower")
    return RestingMode::kUpright;
  if (name == "ball") return RestingMode::kFree;
  return RestingMode::kFaces;
}

ObjectSpec make_object(std::string name, std::string label, std::vector<PartSpec> parts,
                       std::vector<std::string> properties = {}, ObjectSymmetry symmetry = {}) {
  ObjectSpec o;
  o.resting = declared_resting(name);
  o.symmetry = symmetry;
  o.name = std::move(name);
  o.label = std::move(label);
  o.parts = std::move(parts);
  o.properties = std::move(properties);
  return o;
}

// --- the paper's ten objects -------------------------------------------

ObjectSpec bowl() {  // cereal bowl, 16 cm across, 6.5 cm tall
  PartBuilder p("bowl", 0.25);
  p.shell(0.045, 0.08, 0.065, 0.006, {200, 45, 40}, 14);
  // one colour, turned about its axis it looks the same
  return make_object("bowl", "bowl", {p.take()}, {}, {SymmetryKind::kVertical, {0, 0, 0}});
}

ObjectSpec cup() {  // mug-sized cup, 8 cm across, 10 cm tall, with a handle
  PartBuilder p("cup", 0.2);
  p.shell(0.036, 0.04, 0.10, 0.005, {35, 45, 110}, 12);
  p.box({0.006, 0.008, 0.035}, at(0.060, 0, 0.05), {35, 45, 110});
  p.box({0.012, 0.008, 0.006}, at(0.047, 0, 0.082), {35, 45, 110});
  p.box({0.012, 0.008, 0.006}, at(0.047, 0, 0.021), {35, 45, 110});
  return make_object("cup", "cup", {p.take()});
}

ObjectSpec book() {
  // Children's dinosaur board book, 15 x 7.5 x 2.5 cm (a pocket "little
  // library" volume): thick card pages, so it is one rigid body. Its short
  // side fits the PR2 gripper's 9 cm opening with 7.5 mm to spare each side,
  // so it can be lifted from above like the paper's book (Table 2: 10 crowd
  // grasps); a 23 x 16 cm picture book lying flat could not be.
  PartBuilder p("book", 0.16);
  const Rgb pages{238, 236, 222}, front{40, 150, 70}, back{225, 200, 60};
  p.box_faces({0.075, 0.0375, 0.0125}, at(0, 0, 0.0125), {pages, front, pages, pages, front, back});
  // a dinosaur silhouette on the cover (visual only): darker green blobs
  append_ellipsoid(p.spec().visual, {0.035, 0.014, 0.001}, at(0.005, 0, 0.0255), {20, 90, 35});
  append_ellipsoid(p.spec().visual, {0.012, 0.008, 0.001}, at(0.048, 0.012, 0.0255), {20, 90, 35});
  return make_object("book", "book", {p.take()});
}

ObjectSpec dragon() {  // plush dragon toy, ~18 cm long
  PartBuilder p("dragon", 0.12);
  const Rgb green{60, 170, 60}, purple{130, 60, 160}, yellow{230, 210, 50};
  p.ellipsoid({0.065, 0.032, 0.03}, at(0, 0, 0.029), green, 0.8, 0.1);
  p.sphere(0.024, at(0.07, 0, 0.06), green);
  p.box({0.012, 0.008, 0.006}, at(0.095, 0, 0.055), yellow);                      // snout
  p.box({0.04, 0.01, 0.008}, at_rot(-0.085, 0, 0.025, V3::UnitY(), 0.3), green);  // tail
  p.box({0.03, 0.035, 0.003}, at_rot(-0.005, 0.04, 0.06, V3::UnitX(), 0.5), purple);
  p.box({0.03, 0.035, 0.003}, at_rot(-0.005, -0.04, 0.06, V3::UnitX(), -0.5), purple);
  return make_object("dragon", "dragon", {p.take()});
}

ObjectSpec duck() {  // rubber duck, ~9 cm long
  PartBuilder p("duck", 0.05);
  const Rgb yellow{250, 215, 30}, orange{240, 120, 20};
  p.ellipsoid({0.045, 0.034, 0.028}, at(0, 0, 0.024), yellow, 0.9, 0.15);
  p.sphere(0.022, at(0.022, 0, 0.07), yellow, 0.9);
  p.box({0.012, 0.009, 0.004}, at(0.048, 0, 0.066), orange, 0.9);
  return make_object("duck", "duck", {p.take()});
}

ObjectSpec phone() {  // smartphone 13.8 x 6.7 x 1.2 cm, black screen, silver back
  PartBuilder p("phone", 0.14);
  const Rgb edge{90, 90, 100}, screen{18, 20, 28}, back{185, 185, 195};
  p.box_faces({0.069, 0.0335, 0.006}, at(0, 0, 0.006), {edge, edge, edge, edge, screen, back}, 0.6);
  // same edges all round, screen up: a half-turn about z looks the same
  return make_object("phone", "phone", {p.take()}, {}, {SymmetryKind::kHalfTurn, {0, 0, 0}});
}

ObjectSpec truck() {  // toy truck with free-spinning wheels, 16 cm long
  const Rgb red{210, 40, 30}, blue{40, 90, 200}, black{25, 25, 25};
  PartBuilder body("body", 0.16);
  body.box({0.07, 0.035, 0.018}, at(0, 0, 0.036), red);
  body.box({0.02, 0.032, 0.018}, at(0.045, 0, 0.072), blue);
  std::vector<PartSpec> parts = {body.take()};
  const double wx[2] = {0.045, -0.045}, wy[2] = {0.043, -0.043};
  int k = 0;
  for (double x : wx)
    for (double y : wy) {
      PartBuilder w("wheel" + std::to_string(k++), 0.012);
      // wheel axis along object y: cylinder z rotated onto y
      w.cylinder(0.018, 0.014, at_rot(0, 0, 0, V3::UnitX(), kPi / 2), black, 1.0);
      w.joint(PartJoint::kHinge, at(x, y, 0.018));
      w.spec().hinge_axis = {0, 1, 0};
      parts.push_back(w.take());
    }
  return make_object("truck", "truck", std::move(parts), {"moving_parts"});
}

ObjectSpec basket() {  // woven basket 26 x 18 x 9 cm, two dividers, arched handle
  PartBuilder p("basket", 0.3);
  const Rgb tan{165, 115, 60}, dark{120, 80, 40};
  const double hx = 0.13, hy = 0.09, h = 0.09, t = 0.005;
  p.box({hx, hy, t / 2}, at(0, 0, t / 2), tan);
  p.box({hx, t / 2, h / 2}, at(0, hy - t / 2, h / 2), tan);
  p.box({hx, t / 2, h / 2}, at(0, -hy + t / 2, h / 2), tan);
  p.box({t / 2, hy, h / 2}, at(hx - t / 2, 0, h / 2), tan);
  p.box({t / 2, hy, h / 2}, at(-hx + t / 2, 0, h / 2), tan);
  p.box({t / 2, hy, h * 0.4}, at(hx / 3, 0, h * 0.4), dark);  // dividers
  p.box({t / 2, hy, h * 0.4}, at(-hx / 3, 0, h * 0.4), dark);
  // handle: an arch over the long axis, from one short wall to the other
  const int n = 7;
  const double arch_r = hx - 0.01, top = 0.1;
  for (int i = 0; i < n; ++i) {
    const double a0 = kPi * i / n, a1 = kPi * (i + 1) / n, am = 0.5 * (a0 + a1);
    const V3 c(arch_r * std::cos(am), 0, h + top * std::sin(am));
    const double len = arch_r * (a1 - a0) * 1.1;
    Iso w = at(c.x(), c.y(), c.z());
    w.rotate(Eigen::AngleAxisd(-(am + kPi / 2), V3::UnitY()));
    p.box({len / 2, 0.008, 0.004}, w, dark, 0.9);
  }
  // walls, dividers and the arch are symmetric under a half-turn about z
  return make_object("basket", "basket", {p.take()}, {}, {SymmetryKind::kHalfTurn, {0, 0, 0}});
}

ObjectSpec bone() {  // plastic dog bone, 15 cm long
  PartBuilder p("bone", 0.06);
  const Rgb c{150, 200, 245};
  p.cylinder(0.011, 0.11, at_rot(0, 0, 0.018, V3::UnitY(), kPi / 2), c);
  for (double x : {-0.06, 0.06})
    for (double y : {-0.014, 0.014}) p.sphere(0.018, at(x, y, 0.018), c);
  // one colour, two identical knuckle ends
  return make_object("bone", "bone", {p.take()}, {}, {SymmetryKind::kHalfTurn, {0, 0, 0.018}});
}

// Six meridian stripes of unequal width (4, 3, 3, 4, 3, 3 of 20 segments):
// no turn maps the ball onto itself in colour, so its symmetry is none.
ObjectSpec ball() {  // hacky-sack ball, 6 cm across, knitted (grippy)
  PartBuilder p("ball", 0.05);
  p.sphere(0.03, at(0, 0, 0.03), {240, 130, 30}, 1.0, 6, {120, 40, 150});
  return make_object("ball", "ball", {p.take()});
}

// --- objects with non-visual properties --------------------------------

ObjectSpec bottle() {  // water bottle: wet, slippery body; ribbed, grippy neck
  PartBuilder p("bottle", 0.4);
  const Rgb glass{60, 150, 110}, cap{240, 240, 240};
  p.cylinder(0.035, 0.16, at(0, 0, 0.08), glass, 0.03);
  p.cylinder(0.022, 0.03, at(0, 0, 0.175), glass, 0.03);
  p.cylinder(0.014, 0.06, at(0, 0, 0.22), cap, 1.2);
  ObjectSpec o = make_object("bottle", "bottle", {p.take()}, {"slippery"},
                             {SymmetryKind::kVertical, {0, 0, 0}});
  return o;
}

ObjectSpec hammer() {  // claw hammer: light wooden handle, heavy steel head
  PartBuilder p("hammer", 0.6);
  const Rgb wood{200, 160, 100}, steel{110, 110, 120};
  p.box({0.13, 0.013, 0.013}, at(-0.02, 0, 0.015), wood, 0.9);
  p.box({0.016, 0.055, 0.015}, at(0.125, 0, 0.015), steel, 0.6);
  ObjectSpec o = make_object("hammer", "hammer", {p.take()}, {"off_centre_mass"});
  // 0.1 kg handle centred at x = -0.02, 0.5 kg head at x = 0.125
  o.has_com_override = true;
  o.com = {(0.1 * -0.02 + 0.5 * 0.125) / 0.6, 0, 0.015};
  return o;
}

ObjectSpec toy() {  // toy figure whose hat comes off when it is pulled
  const Rgb white{235, 235, 240}, black{30, 30, 30}, orange{240, 120, 20};
  PartBuilder body("body", 0.3);
  body.cylinder(0.032, 0.08, at(0, 0, 0.04), white);
  body.sphere(0.026, at(0, 0, 0.1), white);
  body.box({0.012, 0.004, 0.004}, at(0.03, 0, 0.102), orange);
  PartBuilder hat("hat", 0.01);
  hat.cylinder(0.03, 0.004, at(0, 0, 0.002), black, 1.0);
  hat.cylinder(0.019, 0.035, at(0, 0, 0.0215), black, 1.0);
  hat.joint(PartJoint::kDetachable, at(0, 0, 0.124));
  hat.spec().break_force = 2.0;  // N: less than the toy's weight (2.9 N)
  return make_object("toy", "toy", {body.take(), hat.take()}, {"detachable"});
}

ObjectSpec flower() {  // potted flower: sturdy pot, blossom breaks when squeezed
  const Rgb pot{150, 85, 50}, stem{50, 140, 50}, petal{235, 60, 120};
  PartBuilder potp("pot", 0.3);
  potp.cylinder(0.035, 0.075, at(0, 0, 0.0375), pot);
  potp.cylinder(0.003, 0.11, at(0, 0, 0.13), stem);
  PartBuilder blossom("blossom", 0.01);
  blossom.sphere(0.028, at(0, 0, 0), petal, 0.9);
  blossom.joint(PartJoint::kRigid, at(0, 0, 0.2));
  blossom.spec().fragile = true;
  blossom.spec().crush_force = 6.0;  // N
  return make_object("flower", "flower", {potp.take(), blossom.take()}, {"fragile"},
                     {SymmetryKind::kVertical, {0, 0, 0}});
}

}  // namespace

std::vector<ObjectSpec> default_objects() {
  return {bowl(), cup(), book(), dragon(), duck(), phone(), truck(), basket(), bone(), ball()};
}

std::vector<ObjectSpec> property_objects() {
  return {bottle(), hammer(), toy(), flower()};
}

std::vector<ObjectSpec> all_generated_objects() {
  std::vector<ObjectSpec> all = default_objects();
  for (ObjectSpec& o : property_objects()) all.push_back(std::move(o));
  return all;
}

Result<ObjectSpec> generated_object(std::string_view name) {
  for (ObjectSpec& o : all_generated_objects())
    if (o.name == name) return std::move(o);
  std::string known;
  for (const ObjectSpec& o : all_generated_objects()) known += (known.empty() ? "" : ", ") + o.name;
  return make_error("not_found",
                    "no generated object named '" + std::string(name) + "' (known: " + known + ")",
                    "object");
}

ObjectExtent object_extent(const ObjectSpec& spec) {
  V3 lo = V3::Constant(1e9), hi = V3::Constant(-1e9);
  for (const PartSpec& part : spec.parts) {
    const Iso part_pose = to_isometry(part.pose_in_object);
    // visual vertices bound the object well enough and cover every shape kind
    const auto& p = part.visual.positions;
    for (std::size_t i = 0; i + 2 < p.size(); i += 3) {
      const V3 v = part_pose * V3(p[i], p[i + 1], p[i + 2]);
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  }
  if (lo.x() > hi.x()) lo = hi = V3::Zero();
  return {from_eigen(lo), from_eigen(hi)};
}

}  // namespace grasplab::sim
