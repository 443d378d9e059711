// Simulated data sets with ground truth, recorded in a real database as
// demonstration records, so the learning pipeline runs from the database
// exactly as on lab data (SPEC §3 "Demonstration record").
//
// Each demonstration: the object alone at a fresh random resting pose,
// the head-camera segmentation (captured before the grasp disturbs it),
// the head image (JPEG), a grasp chosen by the profile and executed in the
// simulator; only successful pickups become demonstrations (as in the lab),
// with the executed gripper pose (base_link), both fingers' pressure
// arrays while holding, the label and the ground truth (object name, pose).
//
// Profiles:
//   expert  consistent grasps, the ones an expert knows work: the best
//           kind (and, when it also lifts on half the calibration tries, the
//           second best, alternated over the views) chosen once per object among top-down over the
//           centre closing across the narrow side (sim::top_down_grasp_for; towards the centre of
//           mass on off-centre objects), top-down off-centre by ±30 % of the half length, and side
//           grasps of the sturdy root part at 30 / 50 / 75 % of its height, and top-down on the rim
//           closing radially (a finger either side of a bowl's wall), by trying each on
//           `expert_calibration_poses` poses, as planned and displaced as a recognised pose
//           displaces it; noise 3 mm / 3°.
//   crowd   novice-like: top-down grasps with offsets up to 35 % of the
//           half length, yaw noise ±20°, height noise, side grasps at
//           random heights, and 15 % poor grasps (offsets to 85 %, yaw
//           ±60°); mislabels at `mislabel_rate`.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/sim/object_spec.hpp"
#include "grasplab/trials/sim_grasp_tester.hpp"

namespace grasplab::storage {
class Store;
}

namespace grasplab::trials {

enum class DemoProfile { kCrowd, kExpert };
std::string to_string(DemoProfile p);
Result<DemoProfile> profile_from_string(const std::string& s);  // "crowd" | "expert"

struct GenerateParams {
  std::vector<sim::ObjectSpec> objects;  // 1 .. 64
  int views_per_object = 10;             // demonstrations wanted per object, 1 .. 500
  DemoProfile profile = DemoProfile::kCrowd;
  std::uint64_t seed = 1;
  double mislabel_rate = 0.0;     // 0 .. 0.5, crowd labels swapped for another object's
  int max_attempts_per_view = 6;  // pickup attempts per wanted demonstration, 1 .. 50
  // Fair coverage: an object with fewer than min(min_per_object,
  // views_per_object) demonstrations after its wanted views gets up to
  // `extra_attempts_per_object` more pickup attempts (fresh poses, the same
  // profile), stopping as soon as it has that many. An object the profile
  // rarely lifts (the crowd's dragon) then still gets a model; one the
  // gripper cannot pick up at all (an object wider than the opening both
  // ways) costs the bounded extra attempts and stays at 0. An expert with no demonstration of the
  // object yet moves on to the next grasp kind for each extra view (its calibrated kind failed on
  // every wanted view). 0 .. 500 each; 0 = off.
  int min_per_object = 3;
  int extra_attempts_per_object = 30;
  int expert_calibration_poses = 5;  // expert: placements per strategy when choosing, 1 .. 10
  bool head_image = true;
  int jpeg_quality = 75;
  std::string study_name;  // empty: "simulated <profile> (<N> objects)"
  std::int64_t now_ms = 0;
  TrialSceneParams scene;
};

struct GenerateReport {
  std::int64_t study_id = 0, condition_id = 0, session_id = 0;
  int demonstrations = 0, attempts = 0, failed_pickups = 0, mislabelled = 0;
  std::map<std::string, int> per_object;           // demonstrations recorded
  std::map<std::string, int> attempts_per_object;  // pickup attempts, extra ones included
  int extra_attempts = 0;                          // attempts spent on fair coverage
  std::map<std::string, int> expert_strategy;      // expert profile: the grasp kind chosen
  // expert profile: the second kind, alternated with the first over the
  // views (odd views), for objects whose second-best kind lifted on at
  // least half the calibration tries; absent otherwise
  std::map<std::string, int> expert_second_strategy;
  double seconds = 0;
};

// (done, total) after every attempt.
using Progress = std::function<void(int done, int total)>;

// Errors: invalid_argument naming the parameter; storage's errors.
Result<GenerateReport> generate_demonstrations(storage::Store& store, const GenerateParams& params,
                                               const Progress& progress = {});

inline constexpr int kExpertStrategies = 7;
// "top-down centre", "side 50 %", "side 30 %", "top-down +30 %", "top-down -30 %", "side 75 %",
// "top-down rim"
const char* expert_strategy_name(int strategy);

// The profile's grasp for the placed object (tool frame in base_link),
// drawn from `seed`; `expert_strategy` (0 .. kExpertStrategies-1) selects
// the expert's grasp kind. Exposed for tests.
Eigen::Isometry3d profile_grasp(DemoProfile profile, const sim::ObjectSpec& spec,
                                const PlacedObject& placed, sim::Environment& env,
                                std::uint64_t seed, int expert_strategy = 0);

// The expert strategy that lifts the object most often on `poses`
// calibration placements, each tried with the grasp as planned and displaced
// by 1 cm and up to 5 degrees (the error a recognised pose adds), so a kind
// that works only when placed exactly loses to a tolerant one. Ties: the
// earlier kind in the expert's order (top-down centre first; the sturdy part
// first for objects with delicate parts).
int choose_expert_strategy(SimGraspTester& tester, const sim::ObjectSpec& spec, std::uint64_t seed,
                           int poses = 5);

// The calibration behind it: kinds tried in the expert's order (stopping
// once two lifted on every try), ranked by successes, best first.
struct ExpertCalibration {
  std::vector<std::pair<int, int>> ranked;  // (kind, successes of `tries`)
  int tries = 0;                            // 2 per pose: as planned, displaced
};
ExpertCalibration calibrate_expert(SimGraspTester& tester, const sim::ObjectSpec& spec,
                                   std::uint64_t seed, int poses = 5);

}  // namespace grasplab::trials
