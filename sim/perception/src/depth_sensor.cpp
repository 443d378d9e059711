#include "grasplab/sim/depth_sensor.hpp"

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

double uniform01(std::uint64_t seed, std::size_t pixel, std::uint64_t stream) {
  const std::uint64_t h = mix(seed ^ mix(pixel * 4 + stream));
  return (static_cast<double>(h >> 11) + 0.5) * (1.0 / 9007199254740992.0);  // (0, 1)
}

double gaussian(std::uint64_t seed, std::size_t pixel) {
  const double u1 = uniform01(seed, pixel, 0);
  const double u2 = uniform01(seed, pixel, 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

}  // namespace

void apply_depth_noise(std::vector<float>& depth_m, int width, int height,
                       const DepthNoiseModel& model, std::uint64_t seed) {
  if (width <= 0 || height <= 0) return;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (depth_m.size() != n) return;

  // the exact image, read while the output is written (buffer kept per thread)
  thread_local std::vector<float> exact;
  exact.assign(depth_m.begin(), depth_m.end());
  for (float& z : exact)
    if (!std::isfinite(z) || z < 0) z = 0;

  const double tan_max = std::tan(model.max_incidence_rad);
  const double kq = model.quant_coeff > 0 ? 1.0 / model.quant_coeff : 0.0;
  const double f = model.focal_px > 0 ? model.focal_px : 525.0;

  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * width + u;
      const double z = exact[i];
      float& out = depth_m[i];
      if (z <= 0 || z < model.min_range_m || z > model.max_range_m) {
        out = 0;
        continue;
      }

      // neighbours: edges are jumps to background or to another surface
      const double jump = model.edge_jump_m + 0.01 * z;
      bool edge = false;
      double nb[4] = {0, 0, 0, 0};  // left, right, up, down; 0 = outside / no surface
      const int du[4] = {-1, 1, 0, 0};
      const int dv[4] = {0, 0, -1, 1};
      for (int k = 0; k < 4; ++k) {
        const int uu = u + du[k], vv = v + dv[k];
        if (uu < 0 || vv < 0 || uu >= width || vv >= height) continue;
        nb[k] = exact[static_cast<std::size_t>(vv) * width + uu];
        if (nb[k] <= 0 || std::abs(nb[k] - z) > jump) edge = true;
      }
      if (edge && model.edge_dropout > 0 && uniform01(seed, i, 2) < model.edge_dropout) {
        out = 0;
        continue;
      }

      // incidence angle from the depth gradient, tan(theta) ~ |grad z| f / z.
      // The smaller one-sided difference is used so that an occlusion edge
      // (one side continuous) is not mistaken for a grazing surface (both
      // sides steep).
      auto slope = [&](double a, double b) {
        const bool va = a > 0, vb = b > 0;
        if (va && vb) return std::min(std::abs(z - a), std::abs(b - z));
        if (va) return std::abs(z - a) <= jump ? std::abs(z - a) : 0.0;
        if (vb) return std::abs(b - z) <= jump ? std::abs(b - z) : 0.0;
        return 0.0;
      };
      const double gx = slope(nb[0], nb[1]);
      const double gy = slope(nb[2], nb[3]);
      const double tan_theta = std::sqrt(gx * gx + gy * gy) * f / z;
      if (tan_theta > tan_max) {
        out = 0;
        continue;
      }

      if (model.random_dropout > 0 && uniform01(seed, i, 3) < model.random_dropout) {
        out = 0;
        continue;
      }

      double zn = z;
      if (model.enable_noise) zn += model.sigma_at(z) * gaussian(seed, i);
      if (kq > 0 && zn > 0) {
        // depth from a disparity measured in fixed steps: z = kq / integer
        const double q = std::round(kq / zn);
        zn = q > 0 ? kq / q : 0.0;
      }
      out = (zn >= model.min_range_m && zn <= model.max_range_m) ? static_cast<float>(zn) : 0.0f;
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
