#include "grasplab/sim/depth_sensor.hpp"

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

// inverse normal CDF (Acklam's rational approximation, relative error < 1.2e-9)
double inverse_normal_cdf(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  if (p < 0.02425) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - 0.02425) return -inverse_normal_cdf(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

// standard normal samples at 65536 evenly spaced quantiles: a table lookup
// per pixel instead of log/cos (tails cut at ~4.3 sigma)
const std::vector<float>& normal_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (std::size_t i = 0; i < t.size(); ++i)
      t[i] = static_cast<float>(inverse_normal_cdf((static_cast<double>(i) + 0.5) / 65536.0));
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
