// The strict ground-truth test of a recovered object pose, up to the
// object's declared symmetry (symmetry.hpp). Used for every label and
// figure the learning core reports: merge-pair labels, registration and
// recognition accuracy. Only included by .cpp files (Eigen).
//
// An estimate is right when, for the symmetry rotation g that fits it best,
// the estimated object pose and (true pose * g) differ by at most
// max_translation at a reference point (normally the observed cloud's
// centroid, where a slide or turn is felt) and by at most max_rotation.
// There is no "lies on the surface" fallback: a truck turned end for end
// lies on its own surface and is wrong.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "grasplab/core/eigen.hpp"
#include "grasplab/core/symmetry.hpp"

namespace grasplab {

struct PoseTolerance {
  double max_translation = 0.01;  // m, at the reference point
  double max_rotation = 0.1745;   // rad (10 degrees)
};

struct PoseError {
  double translation = 0;  // m, at the reference point
  double rotation = 0;     // rad, [0, pi]
  bool within(const PoseTolerance& t) const {
    return translation <= t.max_translation && rotation <= t.max_rotation;
  }
};

// Error of `estimate` against `truth` (both object frame -> some frame F,
// metres) up to `symmetry` (in the object frame). `reference` is a point in
// the OBJECT frame (e.g. the observed cloud's centroid taken into the object
// frame by the true pose); the translation error is the distance between
// where the two poses put it.
inline PoseError pose_error(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth,
                            const ObjectSymmetry& symmetry, const Eigen::Vector3d& reference) {
  // the symmetry rotation g (about `centre`, object frame) that best explains
  // the estimate: estimate ~ truth * g
  const Eigen::Vector3d centre = to_eigen(symmetry.centre);
  const Eigen::Matrix3d m = (truth.linear().transpose() * estimate.linear());
  auto about_centre = [&](const Eigen::Matrix3d& r) {
    Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
    g.linear() = r;
    g.translation() = centre - r * centre;
    return g;
  };
  auto error_for = [&](const Eigen::Isometry3d& g) {
    const Eigen::Isometry3d t = truth * g;
    PoseError e;
    e.translation = (estimate * reference - t * reference).norm();
    e.rotation = Eigen::AngleAxisd(t.linear().transpose() * estimate.linear()).angle();
    return e;
  };
  switch (symmetry.kind) {
    case SymmetryKind::kNone:
      return error_for(Eigen::Isometry3d::Identity());
    case SymmetryKind::kHalfTurn: {
      const PoseError a = error_for(Eigen::Isometry3d::Identity());
      const PoseError b = error_for(about_centre(
          Eigen::AngleAxisd(3.14159265358979323846, Eigen::Vector3d::UnitZ()).matrix()));
      return b.rotation < a.rotation ? b : a;
    }
    case SymmetryKind::kVertical: {
      const double yaw = std::atan2(m(1, 0) - m(0, 1), m(0, 0) + m(1, 1));
      return error_for(about_centre(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).matrix()));
    }
    case SymmetryKind::kFull:
      return error_for(about_centre(m));
  }
  return error_for(Eigen::Isometry3d::Identity());
}

// The pair form: a registration `estimate` maps a target view's coordinates
// into a base view's (both in base_link of their view). The object's true
// poses in the two views are base_object and target_object (object ->
// base_link of that view); `target_centroid` is the target cloud's centroid
// in its own view. The implied object pose (estimate * target_object) is
// judged against base_object: the translation error is |estimate * c -
// truth_g * c| at that centroid c, i.e. where the registration put the
// observed part against where it belongs.
inline PoseError pair_pose_error(const Eigen::Isometry3d& estimate,
                                 const Eigen::Isometry3d& base_object,
                                 const Eigen::Isometry3d& target_object,
                                 const ObjectSymmetry& symmetry,
                                 const Eigen::Vector3d& target_centroid) {
  return pose_error(estimate * target_object, base_object, symmetry,
                    target_object.inverse() * target_centroid);
}

}  // namespace grasplab
