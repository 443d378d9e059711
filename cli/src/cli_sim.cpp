// `grasplab sim ...`: look at the simulated lab without a server.
//   grasplab sim snapshot --seed 7 --camera head --out head.jpg --clouds clouds.pcd
//   grasplab sim grasp --seed 7 --object cup
//   grasplab sim objects
#include "cli_sim.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/eigen.hpp"
#include "grasplab/core/pcd.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/sim/grasp_executor.hpp"
#include "grasplab/sim/mesh_import.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/sim/resting_poses.hpp"

namespace grasplab::cli {
namespace {

constexpr const char* kUsage =
    "usage: grasplab sim <snapshot|grasp|objects> [options]\n"
    "\n"
    "  snapshot   render a camera and segment the table-top objects\n"
    "    --seed N            scene seed (0 .. 2^63), default 7\n"
    "    --camera NAME       head | left_forearm | right_forearm, default head\n"
    "    --out FILE.jpg      write the camera image (JPEG)\n"
    "    --quality Q         JPEG quality 1..100, default 90\n"
    "    --clouds FILE.pcd   write the segmented object clouds (binary PCD,\n"
    "                        field 'label' = cluster number, base_link frame) and\n"
    "                        FILE.json beside it: each cluster's true object and pose\n"
    "    --varied-poses      lay each object as it declares (upright, a stable face,\n"
    "                        or settled from a random drop) instead of upright\n"
    "  grasp      a scripted top-down grasp of one object; prints what happened\n"
    "    --seed N            scene seed, default 7\n"
    "    --object NAME       object to grasp (see 'grasplab sim objects')\n"
    "    --offset M          shift along the object's long axis, metres (-0.3..0.3)\n"
    "  objects    list the objects, their properties and how they rest; for\n"
    "             \"faces\" the stable poses of drop tests with their frequencies\n"
    "\n"
    "  common: --objects default|properties|all   the scene's object set\n"
    "          --object-file FILE.json            add an imported object (repeatable)\n";

struct Options {
  std::string sub;
  std::uint64_t seed = 7;
  std::string camera = "head";
  std::string out, clouds;
  int quality = 90;
  std::string object;
  double offset = 0;
  std::string object_set = "default";
  std::vector<std::string> object_files;
  bool varied_poses = false;
};

bool parse_number(std::string_view text, double lo, double hi, double& out) {
  char* end = nullptr;
  const std::string s(text);
  out = std::strtod(s.c_str(), &end);
  return end && *end == '\0' && !s.empty() && out >= lo && out <= hi;
}

// Parses argv[1..]; prints the error and returns false on bad input.
bool parse(int argc, char** argv, Options& o) {
  if (argc < 2) return false;
  o.sub = argv[1];
  for (int i = 2; i < argc; ++i) {
    const std::string_view flag = argv[i];
    if (flag == "--help" || flag == "-h") return false;
    if (flag == "--varied-poses") {
      o.varied_poses = true;
      continue;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "grasplab sim: %s needs a value\n", argv[i]);
      return false;
    }
    const std::string_view v = argv[++i];
    double d = 0;
    if (flag == "--seed") {
      if (!parse_number(v, 0, 9.2e18, d)) {
        std::fprintf(stderr, "grasplab sim: --seed must be a whole number >= 0\n");
        return false;
      }
      o.seed = static_cast<std::uint64_t>(d);
    } else if (flag == "--camera") {
      o.camera = v;
    } else if (flag == "--out") {
      o.out = v;
    } else if (flag == "--clouds") {
      o.clouds = v;
    } else if (flag == "--quality") {
      if (!parse_number(v, 1, 100, d)) {
        std::fprintf(stderr, "grasplab sim: --quality must be 1..100\n");
        return false;
      }
      o.quality = static_cast<int>(d);
    } else if (flag == "--object") {
      o.object = v;
    } else if (flag == "--offset") {
      if (!parse_number(v, -0.3, 0.3, d)) {
        std::fprintf(stderr, "grasplab sim: --offset must be -0.3..0.3 m\n");
        return false;
      }
      o.offset = d;
    } else if (flag == "--objects") {
      o.object_set = v;
      if (v != "default" && v != "properties" && v != "all") {
        std::fprintf(stderr, "grasplab sim: --objects must be default, properties or all\n");
        return false;
      }
    } else if (flag == "--object-file") {
      if (o.object_files.size() >= 32) {
        std::fprintf(stderr, "grasplab sim: at most 32 --object-file\n");
        return false;
      }
      o.object_files.emplace_back(v);
    } else {
      std::fprintf(stderr, "grasplab sim: unknown option '%s'\n", argv[i - 1]);
      return false;
    }
  }
  return true;
}

Result<std::unique_ptr<sim::Environment>> make_environment(const Options& o) {
  sim::EnvironmentConfig c;
  c.seed = o.seed;
  c.varied_poses = o.varied_poses;
  if (o.object_set == "default") c.objects = sim::default_objects();
  if (o.object_set == "properties") c.objects = sim::property_objects();
  if (o.object_set == "all") c.objects = sim::all_generated_objects();
  for (const std::string& f : o.object_files) {
    Result<sim::ObjectSpec> spec = sim::load_object_description(f);
    if (!spec) return spec.error();
    c.objects.push_back(std::move(spec.value()));
  }
  return sim::Environment::create(c);
}

int snapshot(const Options& o) {
  Result<sim::CameraId> camera = sim::camera_from_string(o.camera);
  if (!camera) {
    std::fprintf(stderr, "grasplab sim snapshot: %s\n", camera.error().to_string().c_str());
    return 2;
  }
  Result<std::unique_ptr<sim::Environment>> env = make_environment(o);
  if (!env) {
    std::fprintf(stderr, "grasplab sim snapshot: %s\n", env.error().to_string().c_str());
    return 2;
  }
  std::printf("scene seed %llu: %d objects\n", static_cast<unsigned long long>(o.seed),
              (*env)->object_count());
  for (const sim::ObjectState& s : (*env)->objects()) {
    std::printf("  %-8s at (%.3f, %.3f, %.3f) m, section %d", s.name.c_str(), s.pose.position.x,
                s.pose.position.y, s.pose.position.z, s.section);
    if (o.varied_poses) {
      // which way up it lies: the table's up in the object's frame
      const Eigen::Vector3d up =
          to_isometry(s.pose).linear().transpose() * Eigen::Vector3d::UnitZ();
      std::printf(", up (%.2f, %.2f, %.2f) in its frame", up.x(), up.y(), up.z());
    }
    std::printf("\n");
  }
  if (!o.out.empty()) {
    Result<std::vector<std::uint8_t>> jpeg = (*env)->render_jpeg(*camera, o.quality);
    if (!jpeg) {
      std::fprintf(stderr, "grasplab sim snapshot: %s\n", jpeg.error().to_string().c_str());
      return 1;
    }
    std::ofstream f(o.out, std::ios::binary);
    f.write(reinterpret_cast<const char*>(jpeg->data()),
            static_cast<std::streamsize>(jpeg->size()));
    if (!f) {
      std::fprintf(stderr, "grasplab sim snapshot: cannot write %s\n", o.out.c_str());
      return 1;
    }
    std::printf("wrote %s (%zu bytes, %s camera)\n", o.out.c_str(), jpeg->size(), o.camera.c_str());
  }
  if (!o.clouds.empty()) {
    Result<std::vector<sim::ObjectCluster>> clusters = (*env)->segment_objects();
    if (!clusters) {
      std::fprintf(stderr, "grasplab sim snapshot: %s\n", clusters.error().to_string().c_str());
      return 1;
    }
    PointCloud all;
    std::vector<std::uint32_t> labels;
    for (std::size_t i = 0; i < clusters->size(); ++i) {
      const sim::ObjectCluster& c = (*clusters)[i];
      std::printf("  cluster %zu: %zu points, truth %s (%.0f %%)\n", i + 1, c.segment.cloud.size(),
                  c.truth_object.empty() ? "-" : c.truth_object.c_str(),
                  100.0 * c.segment.truth_fraction);
      all.points.insert(all.points.end(), c.segment.cloud.points.begin(),
                        c.segment.cloud.points.end());
      labels.insert(labels.end(), c.segment.cloud.size(), static_cast<std::uint32_t>(i + 1));
    }
    std::ofstream f(o.clouds, std::ios::binary);
    const std::string pcd = encode_pcd_binary(all, &labels);
    f.write(pcd.data(), static_cast<std::streamsize>(pcd.size()));
    if (!f) {
      std::fprintf(stderr, "grasplab sim snapshot: cannot write %s\n", o.clouds.c_str());
      return 1;
    }
    std::printf("wrote %s (%zu clusters, %zu points)\n", o.clouds.c_str(), clusters->size(),
                all.size());
    // the ground truth beside it, for scoring outside grasplab (docs/import.md)
    std::filesystem::path truth_path(o.clouds);
    truth_path.replace_extension(".json");
    if (truth_path == std::filesystem::path(o.clouds)) truth_path += ".json";
    auto pose_json = [](const Pose& p) {
      return nlohmann::json{
          {"position", {{"x", p.position.x}, {"y", p.position.y}, {"z", p.position.z}}},
          {"orientation",
           {{"w", p.orientation.w},
            {"x", p.orientation.x},
            {"y", p.orientation.y},
            {"z", p.orientation.z}}},
          {"frame", p.frame}};
    };
    nlohmann::json truth;
    truth["cloud"] = std::filesystem::path(o.clouds).filename().string();
    truth["frame"] = kBaseFrame;
    truth["scene_seed"] = o.seed;
    truth["camera"] = o.camera;
    nlohmann::json cl = nlohmann::json::array();
    for (std::size_t i = 0; i < clusters->size(); ++i) {
      const sim::ObjectCluster& c = (*clusters)[i];
      nlohmann::json e{{"label", i + 1},
                       {"points", c.segment.cloud.size()},
                       {"truth_fraction", c.segment.truth_fraction},
                       {"object", nullptr},
                       {"object_label", nullptr},
                       {"pose", nullptr}};
      for (const sim::ObjectState& s : (*env)->objects())
        if (!c.truth_object.empty() && s.name == c.truth_object) {
          e["object"] = s.name;
          e["object_label"] = s.label;
          e["pose"] = pose_json(s.pose);
        }
      cl.push_back(std::move(e));
    }
    truth["clusters"] = std::move(cl);
    nlohmann::json objs = nlohmann::json::array();
    for (const sim::ObjectState& s : (*env)->objects())
      objs.push_back({{"name", s.name}, {"label", s.label}, {"pose", pose_json(s.pose)}});
    truth["objects"] = std::move(objs);
    std::ofstream tf(truth_path, std::ios::trunc);
    tf << truth.dump(2) << "\n";
    tf.close();
    if (!tf) {
      std::fprintf(stderr, "grasplab sim snapshot: cannot write %s\n", truth_path.c_str());
      return 1;
    }
    std::printf("wrote %s (ground truth of %zu clusters)\n", truth_path.c_str(), clusters->size());
  }
  return 0;
}

int grasp(const Options& o) {
  if (o.object.empty()) {
    std::fprintf(stderr, "grasplab sim grasp: --object is required\n");
    return 2;
  }
  Result<std::unique_ptr<sim::Environment>> env = make_environment(o);
  if (!env) {
    std::fprintf(stderr, "grasplab sim grasp: %s\n", env.error().to_string().c_str());
    return 2;
  }
  Result<sim::GraspPlan> plan = sim::top_down_grasp_for(**env, o.object, o.offset);
  if (!plan) {
    std::fprintf(stderr, "grasplab sim grasp: %s\n", plan.error().to_string().c_str());
    return 2;
  }
  const Eigen::Vector3d p = plan->grasp.translation();
  std::printf("grasping %s with the %s gripper at (%.3f, %.3f, %.3f) m\n", o.object.c_str(),
              std::string(sim::arm_name(plan->arm)).c_str(), p.x(), p.y(), p.z());
  const sim::GraspTrial t = sim::execute_grasp(**env, *plan);
  for (const sim::SimEvent& e : t.events)
    std::printf("  %6.2f s  %-18s %s%s%s\n", e.sim_time,
                std::string(sim::to_string(e.type)).c_str(), e.object.c_str(),
                e.detail.empty() ? "" : "  ", e.detail.c_str());
  if (t.succeeded) {
    const sim::GripperReading g = (*env)->gripper(plan->arm);
    std::printf("result: picked up %s (gripper opening %.1f mm)\n", t.object.c_str(),
                1000.0 * g.opening);
    return 0;
  }
  std::printf("result: failed (%s)\n", t.detail.c_str());
  return 1;
}

// "+z up" when an up-vector (object frame) lies along an axis, else its numbers.
std::string describe_up(const Eigen::Vector3d& up) {
  static const char* kAxis[3] = {"x", "y", "z"};
  char buf[64];
  for (int k = 0; k < 3; ++k)
    if (std::abs(up[k]) > 0.985) {  // within 10 degrees
      std::snprintf(buf, sizeof buf, "%s%s up", up[k] > 0 ? "+" : "-", kAxis[k]);
      return buf;
    }
  std::snprintf(buf, sizeof buf, "up (%.2f, %.2f, %.2f)", up.x(), up.y(), up.z());
  return buf;
}

int objects(const Options& o) {
  std::vector<sim::ObjectSpec> specs = sim::all_generated_objects();
  for (const std::string& f : o.object_files) {
    Result<sim::ObjectSpec> spec = sim::load_object_description(f);
    if (!spec) {
      std::fprintf(stderr, "grasplab sim objects: %s\n", spec.error().to_string().c_str());
      return 2;
    }
    specs.push_back(std::move(spec.value()));
  }
  for (const sim::ObjectSpec& s : specs) {
    const sim::ObjectExtent e = sim::object_extent(s);
    double mass = 0;
    for (const sim::PartSpec& p : s.parts) mass += p.mass;
    std::string props;
    for (const std::string& p : s.properties) props += (props.empty() ? "" : ", ") + p;
    std::printf("%-8s %5.1f x %5.1f x %5.1f cm  %4.0f g  rests %-7s  %s\n", s.name.c_str(),
                100 * (e.max.x - e.min.x), 100 * (e.max.y - e.min.y), 100 * (e.max.z - e.min.z),
                1000 * mass, sim::to_string(s.resting), props.c_str());
    if (s.resting != sim::RestingMode::kFaces) continue;
    // drop tests, computed now (about a second an object)
    Result<std::shared_ptr<const sim::StablePoseSet>> set = sim::stable_poses(s);
    if (!set) {
      std::printf("         stable poses: %s\n", set.error().to_string().c_str());
      continue;
    }
    std::printf("         stable poses (%d of %d drops came to rest):\n", (*set)->settled,
                (*set)->drops);
    for (const sim::StablePose& p : (*set)->poses)
      std::printf("           %5.1f %%  %-24s %5.1f cm tall\n", 100 * p.probability,
                  describe_up(p.up_in_object).c_str(), 100 * p.height);
  }
  return 0;
}

}  // namespace

int run_sim_command(int argc, char** argv) {
  Options o;
  if (!parse(argc, argv, o)) {
    std::fputs(kUsage, argc >= 2 && std::string_view(argv[argc - 1]) == "--help" ? stdout : stderr);
    return argc >= 2 && std::string_view(argv[argc - 1]) == "--help" ? 0 : 2;
  }
  if (o.sub == "snapshot") return snapshot(o);
  if (o.sub == "grasp") return grasp(o);
  if (o.sub == "objects") return objects(o);
  std::fprintf(stderr, "grasplab sim: unknown subcommand '%s'\n\n%s", o.sub.c_str(), kUsage);
  return 2;
}

}  // namespace grasplab::cli
