// Recognition on FRESH scenes: the headline recognition figure. Models are
// built from a study's demonstrations; the queries are the clusters of the
// live segmentation of scenes the models never saw (new seeds, several
// objects on the table at once, the head Kinect's noise), so a cluster may
// be cut by occlusion or hold a neighbour's points, as in the lab.
//
// Each cluster is scored twice against the simulator's ground truth:
//   label  the recognised label is the label of the object most of the
//          cluster's points belong to ("unknown" is wrong);
//   pose   the object pose the recognition implies (model -> scene times
//          the object's pose in the model frame, known from the truth of
//          the model's base view) is within 1 cm (at the cluster's
//          centroid) and 10 degrees of the true pose, up to the object's
//          declared symmetry (core/pose_truth.hpp).
// Frames: base_link, metres.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "grasplab/core/pose_truth.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/learning/dataset.hpp"
#include "grasplab/learning/recognition.hpp"
#include "grasplab/sim/object_spec.hpp"

namespace grasplab::trials {

// What the truth says about a model: the object of its base view (member
// view 0, whose view -> model transform is the identity) and that object's
// pose in the model frame.
struct ModelTruth {
  std::string object;
  Eigen::Isometry3d object_in_model = Eigen::Isometry3d::Identity();
};
// From the truth of the views the models were built from (by view id);
// models whose base view has no truth are left out.
std::map<std::int64_t, ModelTruth> model_truth(const std::vector<learning::ObjectModel>& models,
                                               const std::vector<learning::TruthView>& views);

struct FreshSceneParams {
  std::vector<sim::ObjectSpec> objects;  // the set (1 .. 64); scenes draw from it
  int scenes = 6;                        // 1 .. 200
  std::size_t per_scene = 10;            // objects on the table at once, 1 .. 16
  std::uint64_t seed = 1;                // scene seeds: seed, seed + 1, ...
  PoseTolerance tolerance;
  // clusters with fewer points are not queries (the lab's pickup needs a
  // view of the object; the segmentation keeps tiny fragments too)
  std::size_t min_cluster_points = 60;
  // scenes lay objects as their resting rules allow (sim::EnvironmentConfig::varied_poses)
  bool varied_poses = false;
};

struct FreshObjectResult {
  std::string label;
  ObjectSymmetry symmetry;
  int clusters = 0, right_label = 0, right_pose = 0, unknown = 0;
  int placed = 0;                                    // times the object was on a scene's table
  std::vector<double> rotation_deg, translation_mm;  // error of the right-label answers
  std::map<std::string, int> confused_with;          // wrong labels -> count
};

struct FreshSceneResult {
  int scenes = 0, clusters = 0, right_label = 0, right_pose = 0, unknown = 0;
  int mixed = 0;  // clusters with under 80 % of their points on one object
  std::map<std::string, FreshObjectResult> per_object;  // by object name
  std::vector<double> query_ms;          // per cluster, CPU time of the recognising thread
  std::vector<int> query_registrations;  // per cluster, register_clouds calls (both passes)
  std::vector<bool> query_six_dof;       // per cluster, the 6-DOF pass ran
  int implausible = 0;                   // registered candidates refused as physically impossible
  double label_accuracy() const { return clusters ? double(right_label) / clusters : 0.0; }
  double pose_accuracy() const { return clusters ? double(right_pose) / clusters : 0.0; }
};

// Builds the scenes one by one on this thread (each sim::Environment owns
// an OSMesa context) and recognises every cluster with `recognizer`.
// Deterministic for a seed. Errors: invalid_argument naming the parameter;
// the simulator's errors.
Result<FreshSceneResult> evaluate_fresh_scenes(const learning::Recognizer& recognizer,
                                               const std::map<std::int64_t, ModelTruth>& truth,
                                               const FreshSceneParams& params);

// The recognition settings of the simulated lab: the learning core's
// defaults with the table's workspace (base_link: x 0.2 .. 1.0, y -0.7 ..
// 0.7, z 0.6 .. 1.2 m) for the physical checks.
learning::RecognitionParams lab_recognition_params();

// A Markdown table: per object, clusters, label and pose accuracy, the
// median errors of the right labels, and what it was confused with.
std::string fresh_scene_table(const FreshSceneResult& r);

}  // namespace grasplab::trials
