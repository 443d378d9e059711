#include "grasplab/sim/depth_sensor.hpp"

#include "grasplab/core/stats.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace grasplab::sim {
namespace {

// counter-based random numbers: the value for (seed, pixel, stream) does not
// depend on the order pixels are visited
std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// standard normal samples at 65536 evenly spaced quantiles: a table lookup
// per pixel instead of log/cos (tails cut at ~4.3 sigma)
const std::vector<float>& normal_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (std::size_t i = 0; i < t.size(); ++i)
      t[i] = static_cast<float>(normal_quantile((static_cast<double>(i) + 0.5) / 65536.0));
    return t;
  }();
  return table;
}

}  // namespace

void apply_depth_noise(std::vector<float>& depth_m, int width, int height,
                       const DepthNoiseModel& model, std::uint64_t seed) {
  if (width <= 0 || height <= 0) return;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (depth_m.size() != n) return;

  // the exact image with a one-pixel border that repeats the edge pixels,
  // read while the output is written (buffer kept per thread)
  const std::size_t pw = static_cast<std::size_t>(width) + 2;
  thread_local std::vector<float> exact;
  exact.resize(pw * (static_cast<std::size_t>(height) + 2));
  for (int v = -1; v <= height; ++v) {
    const int sv = std::clamp(v, 0, height - 1);
    const float* src = &depth_m[static_cast<std::size_t>(sv) * width];
    float* dst = &exact[static_cast<std::size_t>(v + 1) * pw];
    for (int u = 0; u < width; ++u) {
      const float z = src[u];
      dst[u + 1] = std::isfinite(z) && z > 0 ? z : 0.0f;
    }
    dst[0] = dst[1];
    dst[width + 1] = dst[width];
  }

  const float tan_max =
      static_cast<float>(std::tan(std::clamp(model.max_incidence_rad, 0.0, 1.5707)));
  const float f = static_cast<float>(model.focal_px > 0 ? model.focal_px : 525.0);
  const float slope_max2 = (tan_max / f) * (tan_max / f);  // (|grad z| / z)^2 above this = grazing
  const double kq = model.quant_coeff > 0 ? 1.0 / model.quant_coeff : 0.0;
  const float zmin = static_cast<float>(model.min_range_m),
              zmax = static_cast<float>(model.max_range_m);
  const float jump0 = static_cast<float>(model.edge_jump_m);
  auto threshold24 = [](double p) {
    return static_cast<std::uint64_t>(std::clamp(p, 0.0, 1.0) * 16777216.0);
  };
  const std::uint64_t edge_t = threshold24(model.edge_dropout);
  const std::uint64_t drop_t = threshold24(model.random_dropout);
  const std::vector<float>& gauss = normal_table();
  const std::uint64_t seed_mix = mix(seed);

  for (int v = 0; v < height; ++v) {
    const float* row = &exact[static_cast<std::size_t>(v + 1) * pw + 1];
    const float* up = row - pw;
    const float* down = row + pw;
    float* out_row = &depth_m[static_cast<std::size_t>(v) * width];
    for (int u = 0; u < width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * width + u;
      const float z = row[u];
      if (!(z >= zmin && z <= zmax)) {  // also no surface (0)
        out_row[u] = 0;
        continue;
      }
      // one hash per pixel: bits 0-15 noise, 16-39 edge dropout, 40-63 random dropout
      const std::uint64_t h = mix(seed_mix ^ (i * 0xd6e8feb86659fd93ull));

      // edges: a neighbour without surface, or a neighbour on a nearer
      // surface (this pixel is the far side of an occluding edge, where the
      // Kinect's projector shadow and mixed pixels are; the near side, e.g.
      // a cup's rim, stays)
      const float jump = jump0 + 0.01f * z;
      const float l = row[u - 1], r = row[u + 1], a = up[u], b = down[u];
      const float dl = std::abs(z - l), dr = std::abs(r - z), da = std::abs(z - a),
                  db = std::abs(b - z);
      const bool edge = l <= 0 || r <= 0 || a <= 0 || b <= 0 || z - l > jump || z - r > jump ||
                        z - a > jump || z - b > jump;
      if (edge && ((h >> 16) & 0xffffff) < edge_t) {
        out_row[u] = 0;
        continue;
      }

      // incidence angle from the depth gradient, tan(theta) ~ |grad z| f / z.
      // The smaller one-sided difference is used so that an occlusion edge
      // (one side continuous) is not mistaken for a grazing surface (both
      // sides steep).
      auto slope = [jump](float dm, float dp, bool vm, bool vp) {
        if (vm && vp) return std::min(dm, dp);
        if (vm) return dm <= jump ? dm : 0.0f;
        if (vp) return dp <= jump ? dp : 0.0f;
        return 0.0f;
      };
      const float gx = slope(dl, dr, l > 0, r > 0);
      const float gy = slope(da, db, a > 0, b > 0);
      if (gx * gx + gy * gy > slope_max2 * z * z) {
        out_row[u] = 0;
        continue;
      }
      if (((h >> 40) & 0xffffff) < drop_t) {
        out_row[u] = 0;
        continue;
      }

      double zn = z;
      if (model.enable_noise) zn += model.sigma_at(z) * gauss[h & 0xffff];
      if (kq > 0 && zn > 0) {
        // depth from a disparity measured in fixed steps: z = kq / integer
        const double q = std::round(kq / zn);
        zn = q > 0 ? kq / q : 0.0;
      }
      out_row[u] =
          (zn >= model.min_range_m && zn <= model.max_range_m) ? static_cast<float>(zn) : 0.0f;
    }
  }
}

void apply_depth_noise(std::vector<float>& depth_m, const CameraIntrinsics& k,
                       const DepthNoiseModel& model, std::uint64_t seed) {
  DepthNoiseModel m = model;
  m.focal_px = 0.5 * (k.fx + k.fy);
  apply_depth_noise(depth_m, k.width, k.height, m, seed);
}

}  // namespace grasplab::sim
