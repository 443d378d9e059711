// Frame pipeline of the head camera at 640x480 on a table-top scene of ten
// objects: render, read-back, JPEG q75, depth noise, depth -> cloud,
// segmentation. Prints median and p95 milliseconds per stage.
//
//   bench_frame_pipeline [frames=200] [objects=10]
//
// llvmpipe uses LP_NUM_THREADS rasteriser threads (default: one per core).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "grasplab/sim/depth_sensor.hpp"
#include "grasplab/sim/jpeg.hpp"
#include "grasplab/sim/point_cloud_builder.hpp"
#include "grasplab/sim/renderer.hpp"
#include "grasplab/sim/segmentation.hpp"
#include "tabletop_scene.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using namespace grasplab;
using namespace grasplab::sim;

double ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

struct Series {
  explicit Series(std::string n) : name(std::move(n)) {}
  std::string name;
  std::vector<double> v;
  double pct(double p) const {
    std::vector<double> s = v;
    std::sort(s.begin(), s.end());
    return s.empty()
               ? 0
               : s[std::min(s.size() - 1, static_cast<std::size_t>(p * (s.size() - 1) + 0.5))];
  }
};

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::max(1, std::atoi(argv[1])) : 200;
  const int n_objects = argc > 2 ? std::max(0, std::atoi(argv[2])) : 10;
  auto created = Renderer::create(640, 480);
  if (!created) {
    std::fprintf(stderr, "renderer: %s\n", created.error().to_string().c_str());
    return 1;
  }
  Renderer& renderer = **created;
  const testing::TabletopScene scene = testing::make_tabletop_scene(renderer, n_objects, 7);
  RenderRequest req;
  req.intrinsics = kinect_intrinsics();
  req.world_from_camera = scene.camera;
  JpegEncoder jpeg;
  std::vector<std::uint8_t> jpg;
  RenderedView view, labelled;
  std::vector<std::uint16_t> labels, labels1;
  const DepthNoiseModel noise;
  const SegmentationParams seg;

  Series draw{"render (draw, rgb+depth)"}, readback{"read-back rgb+depth"}, enc{"JPEG q75"},
      stream{"render + read-back + JPEG"}, label_pass{"render with labels (full)"},
      dnoise{"depth noise"}, cloud{"depth -> cloud (stride 2)"}, segm{"segmentation"},
      total{"whole pipeline"}, seg_voxel{"  crop + voxel grid"},
      seg_plane{"  RANSAC plane + above"}, seg_cluster{"  Euclidean clusters"},
      cloud1{"depth -> cloud (stride 1)"}, segm1{"segmentation (stride-1 cloud)"};
  std::size_t clusters1 = 0;
  std::size_t jpeg_bytes = 0, cloud_points = 0, clusters = 0, voxel_points = 0, above_points = 0,
              inlier_points = 0;
  const int warmup = 5;
  for (int f = 0; f < frames + warmup; ++f) {
    const auto t0 = Clock::now();
    req.want_labels = false;
    if (!renderer.render(req, scene.items, view).ok()) return 1;
    const auto t1 = Clock::now();
    if (!jpeg.encode_rgb_into(view.rgb.data(), view.width, view.height, 75, jpg).ok()) return 1;
    const auto t2 = Clock::now();
    const double d = renderer.last_draw_ms(), r = renderer.last_readback_ms();
    // ground-truth labels: a second render with the label pass
    req.want_labels = true;
    const auto t3 = Clock::now();
    if (!renderer.render(req, scene.items, labelled).ok()) return 1;
    const auto t4 = Clock::now();
    apply_depth_noise(view.depth_m, req.intrinsics, noise, static_cast<std::uint64_t>(f));
    const auto t5 = Clock::now();
    view.labels = labelled.labels;
    const PointCloud pc = depth_to_cloud(view, req.intrinsics, scene.camera, 2, &labels);
    const auto t6 = Clock::now();
    SegmentationStats stats;
    auto objects = segment_tabletop(pc, labels, seg, &stats);
    const auto t7 = Clock::now();
    // the same at full resolution, for reference
    const auto t8 = Clock::now();
    const PointCloud pc1 = depth_to_cloud(view, req.intrinsics, scene.camera, 1, &labels1);
    const auto t9 = Clock::now();
    auto objects1 = segment_tabletop(pc1, labels1, seg);
    const auto t10 = Clock::now();
    if (!objects) {
      std::fprintf(stderr, "segmentation: %s\n", objects.error().to_string().c_str());
      return 1;
    }
    if (f < warmup) continue;
    draw.v.push_back(d);
    readback.v.push_back(r);
    enc.v.push_back(ms(t1, t2));
    stream.v.push_back(ms(t0, t2));
    label_pass.v.push_back(ms(t3, t4));
    dnoise.v.push_back(ms(t4, t5));
    cloud.v.push_back(ms(t5, t6));
    segm.v.push_back(ms(t6, t7));
    seg_voxel.v.push_back(stats.voxel_ms);
    seg_plane.v.push_back(stats.plane_ms);
    seg_cluster.v.push_back(stats.cluster_ms);
    total.v.push_back(ms(t0, t7));  // render twice (plain + labels), noise, cloud, segmentation
    cloud1.v.push_back(ms(t8, t9));
    segm1.v.push_back(ms(t9, t10));
    if (objects1) clusters1 = objects1->size();
    jpeg_bytes = jpg.size();
    cloud_points = pc.size();
    clusters = objects->size();
    voxel_points = stats.voxel_points;
    above_points = stats.above_plane_points;
    inlier_points = stats.plane_inliers;
  }
  const char* lp = std::getenv("LP_NUM_THREADS");
  std::printf("frame pipeline, 640x480 head camera, %d objects, %d frames (LP_NUM_THREADS=%s)\n",
              n_objects, frames, lp ? lp : "default");
  std::printf("%-30s %10s %10s\n", "stage", "median ms", "p95 ms");
  for (const Series* s : {&draw, &readback, &enc, &stream, &label_pass, &dnoise, &cloud, &segm,
                          &seg_voxel, &seg_plane, &seg_cluster, &total, &cloud1, &segm1})
    std::printf("%-30s %10.2f %10.2f\n", s->name.c_str(), s->pct(0.5), s->pct(0.95));
  std::printf("JPEG size %zu bytes, cloud %zu points, %zu clusters (expected %d)\n", jpeg_bytes,
              cloud_points, clusters, n_objects);
  std::printf("stride-1 cloud: %zu clusters\n", clusters1);
  std::printf("segmentation: %zu voxels, %zu table inliers, %zu points above the table\n",
              voxel_points, inlier_points, above_points);
  return 0;
}
