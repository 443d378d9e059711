// Kinect-like depth noise applied to a rendered (exact) depth image.
//
// Model (defaults; sources in docs/perception.md):
//   axial noise   sigma(z) = sigma_base_m + sigma_quad_m * (z - sigma_offset_m)^2
//                 (Nguyen, Izadi, Lovell 2012: 0.0012 + 0.0019 (z - 0.4)^2 m)
//   quantisation  depth comes from disparity in 1/8 pixel steps: step(z) =
//                 quant_coeff * z^2 metres (Khoshelham & Elberink 2012:
//                 ~2.85e-3 z^2)
//   invalid (0)   outside [min_range_m, max_range_m]; surfaces seen at more
//                 than max_incidence_rad from the view ray; pixels on the far
//                 side of a depth jump or next to no surface (object edges,
//                 with probability edge_dropout);
//                 random dropouts with probability random_dropout.
#pragma once

#include <cstdint>
#include <vector>

#include "grasplab/sim/camera.hpp"

namespace grasplab::sim {

struct DepthNoiseModel {
  double sigma_base_m = 0.0012;
  double sigma_quad_m = 0.0019;  // per m^2
  double sigma_offset_m = 0.4;
  double quant_coeff = 2.85e-3;  // per m; 0 disables quantisation
  double min_range_m = 0.5;
  double max_range_m = 4.5;
  double max_incidence_rad = 1.3963;  // 80 degrees between view ray and surface normal
  double focal_px = 525.0;            // focal length used to judge incidence from the image
  double edge_jump_m = 0.02;          // a neighbour this much nearer (+ 1 % of z) makes an edge
  double edge_dropout = 0.6;          // probability an edge pixel is invalid, 0..1
  double random_dropout = 0.003;      // probability any pixel is invalid, 0..1
  bool enable_noise = true;           // false: only invalidation and quantisation

  double sigma_at(double z_m) const {
    const double d = z_m - sigma_offset_m;
    return sigma_base_m + sigma_quad_m * d * d;
  }
  double quant_step_at(double z_m) const { return quant_coeff * z_m * z_m; }
};

// Applies the model in place to a row-major width x height depth image
// (metres along the optical axis, 0 = no surface). Deterministic for a given
// seed and input; invalid pixels become 0. Sizes that do not match are
// ignored (the image is left unchanged). Non-finite inputs become 0.
void apply_depth_noise(std::vector<float>& depth_m, int width, int height,
                       const DepthNoiseModel& model, std::uint64_t seed);

// Same, taking focal_px from the camera's intrinsics (mean of fx, fy).
void apply_depth_noise(std::vector<float>& depth_m, const CameraIntrinsics& k,
                       const DepthNoiseModel& model, std::uint64_t seed);

}  // namespace grasplab::sim
