// Object recognition against a model database (paper §5.3).
//
// The query (base) is registered with each candidate model (target), so
// the transform found is the model's pose in the scene (model frame ->
// base_link). Error (eq. 8):
//   s_err = alpha * norm(dErr) + (1 - alpha) * norm(cErr)
//   norm(dErr) = min(dErr / distance_scale, 1), distance_scale = 1 cm (2 delta)
//   norm(cErr) = min(cErr / colour_scale, 1),   colour_scale = 100 (RGB distance
//                of a clearly different colour; 441.7 is the maximum)
// where dErr and cErr are the merge metrics of the query against the
// registered model. Lowest s_err wins; above unknown_threshold the answer
// is "unknown".
//
// Candidates are pre-filtered by pre-computable attributes through an
// index: a uniform grid over mean colour (cell = colour_radius) finds
// models of similar mean colour in O(1) cells, then size checks (a partial
// view is not larger than its model) and a ranking by attribute distance
// keep at most max_candidates models to register. Registration cost is
// therefore bounded by max_candidates, not the number of models.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/learning/metrics.hpp"
#include "grasplab/learning/object_model.hpp"

namespace grasplab::learning {

struct RecognitionParams {
  double alpha = 0.5;
  double distance_scale = 0.01;    // m
  double colour_scale = 100.0;     // RGB distance
  double unknown_threshold = 0.4;  // s_err above -> unknown
  double delta = kDefaultDelta;
  double colour_radius = 90.0;  // index: max mean-colour distance of candidates
  double size_slack = 1.3;      // query extent may exceed model extent by this factor + 2 cm
  std::size_t max_candidates = 5;
  // Candidates are registered best-ranked first; one whose s_err is below
  // accept_error ends the search (a clear match: the rest are registered
  // only when it is not). 0 = register every candidate (the previous path).
  double accept_error = 0.2;
  // Colour yaw sweep: when a candidate's shape fits (dErr < yaw_sweep_distance)
  // but its colour does not (cErr > yaw_sweep_colour), the registration may
  // have found a turn of a rotationally symmetric object (ball, can, bowl)
  // whose pattern is misaligned; shape cannot tell such turns apart. The
  // model is then turned about the vertical axis through its centre in
  // yaw_sweep_step (rad) steps; the turn whose query points agree best in
  // shape and colour, and that turn refined by 4-DOF ICP, each replace the
  // registration's pose if their s_err is lower (the turn as found counts
  // too: on a ball the ICP's yaw is not held by the shape and may drift).
  // Only when query and model mean colours are within yaw_sweep_mean_colour:
  // a turn moves the colours, it cannot change which are there.
  bool yaw_sweep = true;
  double yaw_sweep_distance = 0.005;    // m
  double yaw_sweep_colour = 30.0;       // RGB distance
  double yaw_sweep_mean_colour = 40.0;  // RGB distance of the mean colours
  double yaw_sweep_step = 0.0524;       // rad (3 degrees; a coarse pass at 3 x this first)
  // Physically impossible answers are refused (whatever their error): the
  // query rests on a table under gravity (base_link z up), so the model
  // placed in the scene
  //  - must not reach more than max_below_support (m) below the query's
  //    lowest point (the table is there: the model would be inside it);
  //  - must be upright as one of its member views was: the scene's up,
  //    seen in the model frame, within max_tilt (rad) of the up of a view
  //    merged into the model (a phone is recognised face down only once a
  //    face-down view is in its model; a book never floats upside down);
  //  - must have its centre inside `workspace` (base_link, m) when set.
  bool reject_implausible = true;
  double max_below_support = 0.015;
  double max_tilt = 0.5;
  std::optional<Eigen::AlignedBox3d> workspace;
  PrepareParams prepare;
  RegistrationParams registration;
};

struct Recognition {
  bool known = false;
  std::string label = "unknown";
  std::int64_t model_id = -1;
  Eigen::Isometry3d model_to_scene = Eigen::Isometry3d::Identity();  // model frame -> base_link
  std::vector<ModelGrasp> grasps;  // pose_in_model holds the pose in base_link (scene)
  double error = 1.0;              // s_err of the winner
  MergeMetrics metrics;            // of the winner
  std::size_t candidates = 0;      // models registered
  int registrations = 0;           // register_clouds calls (4-DOF pass + 6-DOF pass)
  bool six_dof_pass = false;       // the 6-DOF pass ran (nothing recognised with gravity)
  int yaw_sweeps = 0;              // colour yaw sweeps run (see RecognitionParams)
  int implausible = 0;             // registered candidates refused as physically impossible
  // Every model registered with its lowest s_err over the passes, lowest
  // first: the winner, then the runner-ups. Models the index did not
  // propose, or not registered because a clear match ended the search
  // (accept_error), are absent.
  struct Scored {
    std::int64_t model_id = -1;
    std::string label;
    double error = 1.0;
    MergeMetrics metrics;
  };
  std::vector<Scored> ranked;
  // Stage timings summed over the registrations (ms, for benchmarks).
  double ms_matching = 0, ms_ransac = 0, ms_icp = 0, ms_metrics = 0;
};

class Recognizer {
 public:
  explicit Recognizer(RecognitionParams params = {});
  ~Recognizer();
  Recognizer(Recognizer&&) noexcept;
  Recognizer& operator=(Recognizer&&) noexcept;

  // Adds a model (prepared here when not yet). Errors: preparation fails.
  Status add_model(ObjectModel model);
  std::size_t size() const;
  const RecognitionParams& params() const;

  // Errors: invalid cloud (empty, NaN, too large, too few points).
  Result<Recognition> recognise(const PointCloud& query) const;
  Result<Recognition> recognise(const PreparedCloud& query) const;
  // Model indices the index proposes for a query (for tests/diagnostics).
  std::vector<std::size_t> candidates(const PreparedCloud& query) const;
  const ObjectModel& model(std::size_t i) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace grasplab::learning
