// Ray-cast partial views of primitive-shape objects.
#include "grasplab/learning/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace grasplab::learning {
namespace {

constexpr double kPi = 3.14159265358979323846;

Primitive box(Eigen::Vector3d size, Eigen::Vector3d at, Rgb c, std::vector<Rgb> faces = {}) {
  Primitive p;
  p.kind = Primitive::Kind::kBox;
  p.size = size;
  p.pose_in_object.translation() = at;
  p.colour = c;
  p.face_colours = std::move(faces);
  return p;
}
Primitive cylinder(double r, double h, Eigen::Vector3d at, Rgb c, std::vector<Rgb> faces = {},
                   const Eigen::Matrix3d& rot = Eigen::Matrix3d::Identity()) {
  Primitive p;
  p.kind = Primitive::Kind::kCylinder;
  p.size = {r, r, h};
  p.pose_in_object.linear() = rot;
  p.pose_in_object.translation() = at;
  p.colour = c;
  p.face_colours = std::move(faces);
  return p;
}
Primitive sphere(double r, Eigen::Vector3d at, Rgb c) {
  Primitive p;
  p.kind = Primitive::Kind::kSphere;
  p.size = {r, r, r};
  p.pose_in_object.translation() = at;
  p.colour = c;
  return p;
}

struct Hit {
  double t = std::numeric_limits<double>::infinity();
  Rgb colour{};
};

Rgb face_colour(const Primitive& p, std::size_t face) {
  return face < p.face_colours.size() ? p.face_colours[face] : p.colour;
}

// Ray o + t d in the primitive's local frame.
void intersect(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) {
  switch (p.kind) {
    case Primitive::Kind::kBox: {
      const Eigen::Vector3d h = 0.5 * p.size;
      double tmin = -1e30, tmax = 1e30;
      int axis = -1;
      bool neg = false;
      for (int a = 0; a < 3; ++a) {
        if (std::abs(d[a]) < 1e-12) {
          if (o[a] < -h[a] || o[a] > h[a]) return;
          continue;
        }
        double t1 = (-h[a] - o[a]) / d[a], t2 = (h[a] - o[a]) / d[a];
        bool n1 = true;
        if (t1 > t2) std::swap(t1, t2), n1 = false;
        if (t1 > tmin) tmin = t1, axis = a, neg = n1;
        tmax = std::min(tmax, t2);
      }
      if (tmin > tmax || tmin <= 0 || axis < 0) return;
      if (tmin < hit->t) {
        hit->t = tmin;
        hit->colour = face_colour(p, static_cast<std::size_t>(2 * axis + (neg ? 1 : 0)));
      }
      return;
    }
    case Primitive::Kind::kCylinder: {
      const double r = p.size.x(), hh = 0.5 * p.size.z();
      // side
      const double a = d.x() * d.x() + d.y() * d.y();
      const double b = 2 * (o.x() * d.x() + o.y() * d.y());
      const double c = o.x() * o.x() + o.y() * o.y() - r * r;
      if (a > 1e-12) {
        const double disc = b * b - 4 * a * c;
        if (disc >= 0) {
          const double t = (-b - std::sqrt(disc)) / (2 * a);
          const double z = o.z() + t * d.z();
          if (t > 0 && std::abs(z) <= hh && t < hit->t) {
            hit->t = t;
            hit->colour = face_colour(p, 0);
          }
        }
      }
      // caps
      if (std::abs(d.z()) > 1e-12) {
        for (int s = 0; s < 2; ++s) {
          const double zc = s == 0 ? hh : -hh;
          const double t = (zc - o.z()) / d.z();
          const Eigen::Vector3d q = o + t * d;
          if (t > 0 && q.x() * q.x() + q.y() * q.y() <= r * r && t < hit->t) {
            hit->t = t;
            hit->colour = face_colour(p, static_cast<std::size_t>(1 + s));
          }
        }
      }
      return;
    }
    case Primitive::Kind::kSphere: {
      const double r = p.size.x();
      const double b = o.dot(d), c = o.squaredNorm() - r * r;
      const double disc = b * b - c;
      if (disc < 0) return;
      const double t = -b - std::sqrt(disc);
      if (t > 0 && t < hit->t) {
        hit->t = t;
        hit->colour = p.colour;
      }
      return;
    }
  }
}

// Points on the part's outline, used for bounds (cylinder rims sampled).
std::vector<Eigen::Vector3d> outline(const Primitive& p) {
  std::vector<Eigen::Vector3d> out;
  switch (p.kind) {
    case Primitive::Kind::kBox:
      for (int i = 0; i < 8; ++i)
        out.push_back(p.pose_in_object * Eigen::Vector3d((i & 1 ? 0.5 : -0.5) * p.size.x(),
                                                         (i & 2 ? 0.5 : -0.5) * p.size.y(),
                                                         (i & 4 ? 0.5 : -0.5) * p.size.z()));
      break;
    case Primitive::Kind::kCylinder:
      for (int i = 0; i < 64; ++i) {
        const double a = 2 * kPi * i / 64;
        for (double z : {-0.5 * p.size.z(), 0.5 * p.size.z()})
          out.push_back(p.pose_in_object *
                        Eigen::Vector3d(p.size.x() * std::cos(a), p.size.x() * std::sin(a), z));
      }
      break;
    case Primitive::Kind::kSphere:
      for (int a = 0; a < 3; ++a)
        for (double s : {-1.0, 1.0}) {
          Eigen::Vector3d v = Eigen::Vector3d::Zero();
          v[a] = s * p.size.x();
          out.push_back(p.pose_in_object * v);
        }
      break;
  }
  return out;
}

}  // namespace

Eigen::AlignedBox3d object_bounds(const SyntheticObject& object) {
  Eigen::AlignedBox3d b;
  for (const auto& p : object.parts)
    for (const auto& v : outline(p)) b.extend(v);
  return b;
}

std::vector<SyntheticObject> default_objects() {
  using V = Eigen::Vector3d;
  const Eigen::Matrix3d lie_x = Eigen::AngleAxisd(kPi / 2, V::UnitY()).toRotationMatrix();
  std::vector<SyntheticObject> o;
  o.push_back({"cereal_box",
               {box(V(0.16, 0.07, 0.22), V(0, 0, 0.11), {200, 30, 30},
                    {{220, 40, 40},
                     {150, 20, 20},
                     {230, 200, 40},
                     {230, 140, 30},
                     {250, 250, 250},
                     {90, 10, 10}})},
               ObjectSymmetry{}});
  o.push_back({"soda_can",
               {cylinder(0.033, 0.12, V(0, 0, 0.06), {30, 60, 200},
                         {{30, 60, 200}, {180, 180, 190}, {120, 120, 130}})},
               ObjectSymmetry{SymmetryKind::kVertical, {0, 0, 0}}});
  o.push_back({"ball",
               {sphere(0.045, V(0, 0, 0.045), {40, 180, 60})},
               ObjectSymmetry{SymmetryKind::kFull, {0, 0, 0.045}}});
  o.push_back({"mug",
               {cylinder(0.04, 0.10, V(0, 0, 0.05), {230, 210, 40}),
                box(V(0.03, 0.015, 0.06), V(0.052, 0, 0.05), {160, 140, 20})},
               ObjectSymmetry{}});
  o.push_back({"bowl",
               {cylinder(0.075, 0.05, V(0, 0, 0.025), {240, 240, 235},
                         {{240, 240, 235}, {200, 120, 60}, {240, 240, 235}})},
               ObjectSymmetry{SymmetryKind::kVertical, {0, 0, 0}}});
  o.push_back({"bracket",
               {box(V(0.14, 0.04, 0.03), V(0, 0, 0.015), {240, 130, 20}),
                box(V(0.03, 0.04, 0.10), V(0.055, 0, 0.08), {200, 90, 10})},
               ObjectSymmetry{}});
  o.push_back({"bottle",
               {cylinder(0.03, 0.16, V(0, 0, 0.08), {130, 40, 170}),
                cylinder(0.013, 0.05, V(0, 0, 0.185), {230, 230, 230})},
               ObjectSymmetry{SymmetryKind::kVertical, {0, 0, 0}}});
  o.push_back({"bone",
               {box(V(0.14, 0.03, 0.03), V(0, 0, 0.02), {150, 100, 60}),
                sphere(0.022, V(0.075, 0.015, 0.022), {170, 120, 70}),
                sphere(0.022, V(0.075, -0.015, 0.022), {170, 120, 70}),
                sphere(0.022, V(-0.075, 0.015, 0.022), {170, 120, 70}),
                sphere(0.022, V(-0.075, -0.015, 0.022), {170, 120, 70})},
               ObjectSymmetry{SymmetryKind::kHalfTurn, {0, 0, 0}}});
  o.push_back(
      {"phone",
       {box(
           V(0.145, 0.072, 0.018), V(0, 0, 0.009), {20, 20, 25},
           {{60, 60, 70}, {60, 60, 70}, {60, 60, 70}, {60, 60, 70}, {40, 160, 200}, {20, 20, 25}})},
       ObjectSymmetry{SymmetryKind::kHalfTurn, {0, 0, 0}}});
  o.push_back({"hammer",
               {cylinder(0.013, 0.22, V(0, 0, 0.013), {180, 60, 120}, {}, lie_x),
                box(V(0.03, 0.09, 0.03), V(0.12, 0, 0.016), {90, 90, 100})},
               ObjectSymmetry{}});
  return o;
}

std::vector<SyntheticObject> unseen_objects() {
  using V = Eigen::Vector3d;
  std::vector<SyntheticObject> o;
  o.push_back({"teal_cube",
               {box(V(0.06, 0.06, 0.06), V(0, 0, 0.03), {20, 150, 140})},
               ObjectSymmetry{SymmetryKind::kHalfTurn, {0, 0, 0}}});
  o.push_back({"tall_tube",
               {cylinder(0.02, 0.25, V(0, 0, 0.125), {250, 120, 180})},
               ObjectSymmetry{SymmetryKind::kVertical, {0, 0, 0}}});
  return o;
}

std::vector<SyntheticObject> object_set(std::size_t count, std::uint64_t seed) {
  auto base = default_objects();
  std::vector<SyntheticObject> out;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> scale(0.7, 1.3);
  std::uniform_int_distribution<int> col(20, 240);
  for (std::size_t i = 0; i < count; ++i) {
    SyntheticObject o = base[i % base.size()];
    if (i >= base.size()) {
      o.name += "_v" + std::to_string(i / base.size());
      const double s = scale(rng);
      o.symmetry.centre = {o.symmetry.centre.x * s, o.symmetry.centre.y * s,
                           o.symmetry.centre.z * s};
      const Rgb c{static_cast<std::uint8_t>(col(rng)), static_cast<std::uint8_t>(col(rng)),
                  static_cast<std::uint8_t>(col(rng))};
      for (auto& p : o.parts) {
        p.size *= s;
        p.pose_in_object.translation() *= s;
        p.colour = {static_cast<std::uint8_t>((p.colour[0] + c[0]) / 2),
                    static_cast<std::uint8_t>((p.colour[1] + c[1]) / 2),
                    static_cast<std::uint8_t>((p.colour[2] + c[2]) / 2)};
        for (auto& f : p.face_colours)
          f = {static_cast<std::uint8_t>((f[0] + c[0]) / 2),
               static_cast<std::uint8_t>((f[1] + c[1]) / 2),
               static_cast<std::uint8_t>((f[2] + c[2]) / 2)};
      }
    }
    out.push_back(std::move(o));
  }
  return out;
}

Eigen::Isometry3d random_table_pose(const SyntheticObject& object, const ViewParams& params,
                                    std::mt19937_64& rng, bool on_side) {
  std::uniform_real_distribution<double> yaw(-kPi, kPi);
  std::uniform_real_distribution<double> ux(params.x_min, params.x_max);
  std::uniform_real_distribution<double> uy(params.y_min, params.y_max);
  Eigen::Isometry3d rest = Eigen::Isometry3d::Identity();
  if (on_side)
    rest.linear() = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() =
      Eigen::AngleAxisd(yaw(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix() * rest.linear();
  double min_z = 1e30;
  for (const auto& p : object.parts)
    for (const auto& v : outline(p)) min_z = std::min(min_z, (pose.linear() * v).z());
  if (!std::isfinite(min_z)) min_z = 0;
  pose.translation() = Eigen::Vector3d(ux(rng), uy(rng), params.table_z - min_z);
  return pose;
}

SyntheticView render_view(const SyntheticObject& object, const Eigen::Isometry3d& object_to_base,
                          const ViewParams& params, std::mt19937_64& rng) {
  SyntheticView v;
  v.label = object.name;
  v.object_to_base = object_to_base;
  v.cloud.frame = "base_link";
  const Eigen::AlignedBox3d ob = object_bounds(object);
  if (ob.isEmpty()) return v;
  const Eigen::Vector3d centre = object_to_base * ob.center();
  const double radius = 0.5 * ob.diagonal().norm() + 0.01;
  const Eigen::Vector3d cam = params.camera;
  const double dist = (centre - cam).norm();
  const Eigen::Vector3d fwd = (centre - cam).normalized();
  Eigen::Vector3d right = fwd.cross(Eigen::Vector3d::UnitZ());
  if (right.norm() < 1e-6) right = Eigen::Vector3d::UnitY();
  right.normalize();
  const Eigen::Vector3d up = right.cross(fwd).normalized();
  const double spacing = std::clamp(params.spacing, 0.002, 0.05);
  const double step = spacing / dist;  // image-plane step at unit depth
  const int half = static_cast<int>(std::ceil(radius / dist / step));
  std::normal_distribution<double> noise(0.0, std::max(0.0, params.noise_sd));
  // each part's inverse pose in base_link, computed once
  std::vector<Eigen::Isometry3d> inv;
  for (const auto& p : object.parts) inv.push_back((object_to_base * p.pose_in_object).inverse());
  for (int iy = -half; iy <= half; ++iy) {
    for (int ix = -half; ix <= half; ++ix) {
      const Eigen::Vector3d d = (fwd + ix * step * right + iy * step * up).normalized();
      Hit hit;
      for (std::size_t k = 0; k < object.parts.size(); ++k) {
        const Eigen::Vector3d lo = inv[k] * cam;
        const Eigen::Vector3d ld = inv[k].linear() * d;
        intersect(object.parts[k], lo, ld, &hit);
      }
      if (!std::isfinite(hit.t)) continue;
      Eigen::Vector3d q = cam + hit.t * d;
      if (params.noise_sd > 0) q += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      ColoredPoint cp;
      cp.x = static_cast<float>(q.x());
      cp.y = static_cast<float>(q.y());
      cp.z = static_cast<float>(q.z());
      cp.r = hit.colour[0];
      cp.g = hit.colour[1];
      cp.b = hit.colour[2];
      v.cloud.points.push_back(cp);
    }
  }
  return v;
}

SyntheticView random_view(const SyntheticObject& object, const ViewParams& params,
                          std::mt19937_64& rng, bool on_side) {
  const Eigen::Isometry3d pose = random_table_pose(object, params, rng, on_side);
  return render_view(object, pose, params, rng);
}

}  // namespace grasplab::learning
