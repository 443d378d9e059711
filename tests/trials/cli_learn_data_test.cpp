// `grasplab learn register | recognise | import | export-models` and
// `grasplab sim snapshot --clouds` ground truth, on real files: clouds of
// simulated demonstrations written as PCD, converted by PCL's own tools
// (Debian's pcl-tools) into every PCD encoding, imported into a fresh
// database, learned from and recognised.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../support/object_files.hpp"
#include "cli_learn.hpp"
#include "cli_run.hpp"
#include "grasplab/core/eigen.hpp"
#include "grasplab/core/pcd.hpp"
#include "grasplab/learning/model_builder.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/trials/object_intake.hpp"
#include "grasplab/trials/object_sets.hpp"
#include "test_db.hpp"

namespace grasplab::cli {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using grasplab::testing::CliRun;

CliRun learn(std::vector<std::string> args) {
  return grasplab::testing::run_cli("learn", std::move(args), run_learn_command);
}

// Runs a shell command; returns its exit code and output (stdout + stderr).
std::pair<int, std::string> shell(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return {-1, "popen failed"};
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int st = ::pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

bool have_tool(const std::string& name) {
  return shell("command -v " + name + " >/dev/null").first == 0;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

void put(const fs::path& p, const std::string& data) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << data;
}

Json pose_json(const Pose& p) {
  return Json{{"position", {{"x", p.position.x}, {"y", p.position.y}, {"z", p.position.z}}},
              {"orientation",
               {{"w", p.orientation.w},
                {"x", p.orientation.x},
                {"y", p.orientation.y},
                {"z", p.orientation.z}}}};
}

Pose pose_from(const Json& g) {
  Pose p;
  p.position = {g["position"]["x"].get<double>(), g["position"]["y"].get<double>(),
                g["position"]["z"].get<double>()};
  p.orientation = {g["orientation"]["w"].get<double>(), g["orientation"]["x"].get<double>(),
                   g["orientation"]["y"].get<double>(), g["orientation"]["z"].get<double>()};
  return p;
}

// A demonstration of the source database, as files of a recording made elsewhere.
struct Recorded {
  std::int64_t id = 0;
  std::string label, object;
  Pose object_pose;
  PointCloud cloud;
  Json side;  // the JSON beside the PCD (docs/import.md)
};

// One simulated data set shared by the tests: the five property objects,
// four crowd demonstrations each (no mislabels), with ground truth.
class LearnData : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    src_ = new trials::testing::TempDb();
    ASSERT_TRUE(src_->store);
    CliRun r = learn({"generate", "--db", src_->path, "--objects", "properties", "--views", "4",
                      "--attempts", "3", "--profile", "crowd", "--mislabel-rate", "0",
                      "--no-images", "--seed", "5"});
    ASSERT_EQ(r.code, 0) << r.err;
    storage::DemonstrationFilter f;
    f.limit = 1000;
    auto list = src_->store->demonstrations().list(f);
    ASSERT_TRUE(list.ok());
    for (const auto& s : *list) {
      auto d = src_->store->demonstrations().get(s.id);
      ASSERT_TRUE(d.ok());
      auto truth = src_->store->demonstrations().ground_truth(s.id);
      ASSERT_TRUE(truth.ok());
      Recorded rec;
      rec.id = s.id;
      rec.label = *s.label;
      rec.object = truth->object_name;
      rec.object_pose = truth->object_pose;
      rec.cloud = d->cloud;
      rec.side = {{"label", rec.label},
                  {"gripper_pose", pose_json(s.gripper_pose)},
                  {"arm", std::string(storage::to_string(s.arm))},
                  {"ground_truth", {{"object", rec.object}, {"pose", pose_json(rec.object_pose)}}}};
      if (d->left_finger.rows > 0)
        rec.side["finger_pressures"] = {{"rows", d->left_finger.rows},
                                        {"cols", d->left_finger.cols},
                                        {"left", d->left_finger.values},
                                        {"right", d->right_finger.values}};
      recorded_->push_back(std::move(rec));
    }
    src_->store.reset();
  }
  static void TearDownTestSuite() {
    delete src_;
    src_ = nullptr;
    recorded_->clear();
  }
  void SetUp() override {
    ASSERT_TRUE(src_ && !recorded_->empty()) << "the shared data set was not generated";
    std::string tmpl = (fs::temp_directory_path() / "grasplab_learn_data_XXXXXX").string();
    ASSERT_TRUE(::mkdtemp(tmpl.data()));
    dir_ = tmpl;
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  // Writes a recording as NAME.pcd (our binary writer) + NAME.json.
  static void write_recording(const fs::path& dir, const std::string& name, const Recorded& r) {
    fs::create_directories(dir);
    put(dir / (name + ".pcd"), encode_pcd_binary(r.cloud));
    put(dir / (name + ".json"), r.side.dump(2));
  }
  static trials::testing::TempDb* src_;
  static std::vector<Recorded>* recorded_;
  fs::path dir_;
};
trials::testing::TempDb* LearnData::src_ = nullptr;
std::vector<Recorded>* LearnData::recorded_ = new std::vector<Recorded>();

// ---------------------------------------------------------------- PCL's files

// PCL's converter writes every encoding; our decoder reads each back to the
// same points and colours, with and without an rgb field.
TEST_F(LearnData, DecodesPcdFilesWrittenByPclTools) {
  for (const char* tool : {"pcl_convert_pcd_ascii_binary", "pcl_xyz2pcd"})
    ASSERT_TRUE(have_tool(tool)) << tool
                                 << " is missing: install Debian's pcl-tools "
                                    "(deploy/install-deps.sh)";
  const Recorded& r = recorded_->front();
  put(dir_ / "ours.pcd", encode_pcd_binary(r.cloud));
  // an xyz-only cloud written by PCL itself from a text file of x y z rows
  {
    std::ofstream xyz(dir_ / "points.xyz");
    xyz.precision(9);
    for (const ColoredPoint& p : r.cloud.points) xyz << p.x << " " << p.y << " " << p.z << "\n";
  }
  auto [c0, o0] = shell("cd " + dir_.string() + " && pcl_xyz2pcd points.xyz xyz.pcd");
  ASSERT_EQ(c0, 0) << o0;
  const char* modes[3] = {"ascii", "binary", "binary_compressed"};
  for (int colour = 0; colour < 2; ++colour)
    for (int m = 0; m < 3; ++m) {
      const std::string in = colour ? "ours.pcd" : "xyz.pcd";
      const std::string out = std::string(colour ? "rgb_" : "xyz_") + modes[m] + ".pcd";
      auto [c, o] = shell("cd " + dir_.string() + " && pcl_convert_pcd_ascii_binary " + in + " " +
                          out + " " + std::to_string(m) + " 8");
      ASSERT_EQ(c, 0) << o;
      const std::string data = slurp(dir_ / out);
      ASSERT_NE(data.find(std::string("DATA ") + modes[m]), std::string::npos)
          << out << " was not written by PCL as " << modes[m];
      auto cloud = decode_pcd(data);
      ASSERT_TRUE(cloud.ok()) << out << ": " << cloud.error().to_string();
      ASSERT_EQ(cloud->size(), r.cloud.size()) << out;
      for (std::size_t i = 0; i < r.cloud.size(); i += 7) {
        const ColoredPoint& a = r.cloud.points[i];
        const ColoredPoint& b = cloud->points[i];
        EXPECT_NEAR(a.x, b.x, 1e-5) << out << " point " << i;
        EXPECT_NEAR(a.y, b.y, 1e-5) << out << " point " << i;
        EXPECT_NEAR(a.z, b.z, 1e-5) << out << " point " << i;
        if (colour) {
          EXPECT_EQ(a.r, b.r) << out << " point " << i;
          EXPECT_EQ(a.g, b.g) << out << " point " << i;
          EXPECT_EQ(a.b, b.b) << out << " point " << i;
        }
      }
    }
}

// ---------------------------------------------------------------- import

TEST_F(LearnData, ImportedRecordingsInEveryPclEncodingBuildModelsThatRecogniseAHeldOutCloud) {
  ASSERT_TRUE(have_tool("pcl_convert_pcd_ascii_binary"))
      << "pcl_convert_pcd_ascii_binary is missing: install Debian's pcl-tools "
         "(deploy/install-deps.sh)";
  // the last demonstration of each object is held out; the others are the recording
  std::map<std::string, const Recorded*> held;
  for (const Recorded& r : *recorded_) held[r.label] = &r;
  const fs::path rec = dir_ / "recording";
  const fs::path heldout = dir_ / "heldout";
  fs::create_directories(rec);
  fs::create_directories(heldout);
  int n = 0;
  for (const Recorded& r : *recorded_) {
    if (held[r.label] == &r) {
      put(heldout / (r.label + ".pcd"), encode_pcd_binary(r.cloud));
      continue;
    }
    // PCL re-encodes each cloud: ascii, binary, binary_compressed in turn
    const std::string name = "demo_" + std::to_string(n);
    put(dir_ / "tmp.pcd", encode_pcd_binary(r.cloud));
    auto [c, o] = shell("pcl_convert_pcd_ascii_binary " + (dir_ / "tmp.pcd").string() + " " +
                        (rec / (name + ".pcd")).string() + " " + std::to_string(n % 3) + " 8");
    ASSERT_EQ(c, 0) << o;
    put(rec / (name + ".json"), r.side.dump(2));
    ++n;
  }
  ASSERT_GE(n, 10);
  trials::testing::TempDb dst;
  dst.store.reset();
  CliRun r = learn({"import", "--db", dst.path, "--study", "recorded in the lab", rec.string()});
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("imported " + std::to_string(n) + ", rejected 0"), std::string::npos)
      << r.out;
  r = learn({"build-models", "--db", dst.path});
  ASSERT_EQ(r.code, 0) << r.err;
  r = learn({"recognise", "--db", dst.path, "--clouds", heldout.string(), "--json"});
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  const Json j = Json::parse(r.out);
  ASSERT_EQ(j["results"].size(), held.size());
  int right = 0;
  for (const Json& q : j["results"]) {
    const std::string want = fs::path(q["file"].get<std::string>()).stem().string();
    EXPECT_TRUE(q["cluster"].is_null());
    if (q["status"] == "recognised" && q["label"] == want) ++right;
    if (q["status"] == "recognised") {
      // the full pose: a unit quaternion and its 4x4 matrix
      const Json& o = q["model_to_scene"]["orientation"];
      const double norm = o["w"].get<double>() * o["w"].get<double>() +
                          o["x"].get<double>() * o["x"].get<double>() +
                          o["y"].get<double>() * o["y"].get<double>() +
                          o["z"].get<double>() * o["z"].get<double>();
      EXPECT_NEAR(norm, 1.0, 1e-6);
      EXPECT_EQ(q["model_to_scene"]["matrix"].size(), 16u);
      ASSERT_GE(q["ranked"].size(), 1u);
      EXPECT_EQ(q["ranked"][0]["model_id"], q["model_id"]) << "the winner ranks first";
      EXPECT_DOUBLE_EQ(q["ranked"][0]["error"].get<double>(), q["error"].get<double>());
    }
  }
  EXPECT_GE(right, static_cast<int>(held.size()) - 1) << r.out;

  // export: PCD + JSON per model that a robot outside grasplab reads
  const fs::path ex = dir_ / "export";
  r = learn({"export-models", "--db", dst.path, "--out", ex.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const Json index = Json::parse(slurp(ex / "models.json"));
  ASSERT_GE(index["models"].size(), held.size());
  std::size_t views = 0;
  for (const Json& m : index["models"]) {
    const Json d = Json::parse(slurp(ex / m["description"].get<std::string>()));
    EXPECT_EQ(d["frame"], "model");
    auto cloud = decode_pcd(slurp(ex / d["cloud"].get<std::string>()));
    ASSERT_TRUE(cloud.ok());
    EXPECT_EQ(cloud->size(), d["points"].get<std::size_t>());
    EXPECT_EQ(cloud->frame, "model");
    views += d["member_views"].size();
    EXPECT_EQ(d["grasps"].size(), d["member_views"].size()) << "one demonstrated grasp per view";
    for (const Json& g : d["grasps"]) {
      EXPECT_TRUE(g["pose"]["position"].contains("x"));
      EXPECT_TRUE(g.contains("probability"));
    }
  }
  EXPECT_EQ(views, static_cast<std::size_t>(n)) << "every imported view is in one model";
}

TEST_F(LearnData, BadRecordingsAreRejectedOneByOneAndNothingIsHalfImported) {
  const fs::path rec = dir_ / "recording";
  write_recording(rec, "good_a", (*recorded_)[0]);
  write_recording(rec, "good_b", (*recorded_)[1]);
  // no JSON beside the PCD
  put(rec / "lonely.pcd", encode_pcd_binary((*recorded_)[2].cloud));
  // a JSON without its PCD
  put(rec / "orphan.json", (*recorded_)[2].side.dump());
  // a typo in a key
  Recorded typo = (*recorded_)[2];
  typo.side["lable"] = typo.side["label"];
  typo.side.erase("label");
  write_recording(rec, "typo", typo);
  // two clusters in one file
  {
    Recorded two = (*recorded_)[3];
    std::vector<std::uint32_t> labels(two.cloud.size(), 1);
    for (std::size_t i = 0; i < labels.size() / 2; ++i) labels[i] = 2;
    put(rec / "two.pcd", encode_pcd_binary(two.cloud, &labels));
    put(rec / "two.json", two.side.dump());
  }
  // a truncated PCD
  {
    const std::string pcd = encode_pcd_binary((*recorded_)[4].cloud);
    put(rec / "cut.pcd", pcd.substr(0, pcd.size() / 2));
    put(rec / "cut.json", (*recorded_)[4].side.dump());
  }
  // an image outside the folder
  Recorded esc = (*recorded_)[5];
  esc.side["image"] = "../secret.jpg";
  write_recording(rec, "escape", esc);
  // a frame other than base_link without its transform
  Recorded cam = (*recorded_)[6];
  cam.side["frame"] = "head_camera";
  write_recording(rec, "camera", cam);

  trials::testing::TempDb dst;
  dst.store.reset();
  CliRun r = learn({"import", "--db", dst.path, "--study", "lab", rec.string()});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.out.find("imported 0, rejected 7"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("rejected lonely.pcd: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no lonely.json beside it"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rejected orphan.json: no orphan.pcd beside it"), std::string::npos);
  EXPECT_NE(r.err.find("typo.json: lable: unknown key"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("2 clusters (field 'label')"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rejected cut.pcd"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("escape.json: image: a file name relative to the folder"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("camera.json: frame_to_base_link: required"), std::string::npos) << r.err;
  {
    auto s = storage::open_store("sqlite:" + dst.path);
    if (s.ok()) {  // the database may not even exist: nothing was written
      auto c = (*s)->demonstrations().count({});
      ASSERT_TRUE(c.ok());
      EXPECT_EQ(*c, 0) << "nothing is half-imported";
    }
  }
  r = learn({"import", "--db", dst.path, "--study", "lab", rec.string(), "--skip-bad"});
  EXPECT_EQ(r.code, 1) << "some were rejected";
  EXPECT_NE(r.out.find("imported 2, rejected 7"), std::string::npos) << r.out;
  r = learn({"import", "--db", dst.path, "--study", "99", rec.string(), "--skip-bad"});
  EXPECT_NE(r.err.find("no study with id 99"), std::string::npos) << r.err;
  r = learn({"import", "--db", dst.path, rec.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--study ID|NAME is required"), std::string::npos);
  r = learn({"import", "--db", dst.path, "--study", "lab", (dir_ / "nowhere").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no directory"), std::string::npos);
  auto s = storage::open_store("sqlite:" + dst.path);
  ASSERT_TRUE(s.ok());
  auto c = (*s)->demonstrations().count({});
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(*c, 2);
}

// A recording in a camera frame is moved into base_link with its transform.
TEST_F(LearnData, ImportMovesACameraFrameRecordingIntoBaseLink) {
  const Recorded& src = (*recorded_)[0];
  Eigen::Isometry3d cam_to_base = Eigen::Isometry3d::Identity();
  cam_to_base.translation() = Eigen::Vector3d(0.1, -0.05, 1.2);
  cam_to_base.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                         Eigen::AngleAxisd(-2.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Isometry3d base_to_cam = cam_to_base.inverse();
  Recorded r = src;
  for (ColoredPoint& p : r.cloud.points) {
    const Eigen::Vector3d q = base_to_cam * Eigen::Vector3d(p.x, p.y, p.z);
    p.x = static_cast<float>(q.x()), p.y = static_cast<float>(q.y()),
    p.z = static_cast<float>(q.z());
  }
  r.side["frame"] = "head_camera";
  r.side["frame_to_base_link"] = pose_json(to_pose(cam_to_base));
  const Eigen::Isometry3d grip = base_to_cam * to_isometry(pose_from(src.side["gripper_pose"]));
  r.side["gripper_pose"] = pose_json(to_pose(grip));
  r.side.erase("ground_truth");
  write_recording(dir_ / "rec", "cam", r);
  trials::testing::TempDb dst;
  dst.store.reset();
  CliRun c = learn({"import", "--db", dst.path, "--study", "camera", (dir_ / "rec").string()});
  ASSERT_EQ(c.code, 0) << c.err;
  auto s = storage::open_store("sqlite:" + dst.path);
  ASSERT_TRUE(s.ok());
  storage::DemonstrationFilter f;
  auto list = (*s)->demonstrations().list(f);
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 1u);
  auto d = (*s)->demonstrations().get(list->front().id);
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(d->cloud.size(), src.cloud.size());
  for (std::size_t i = 0; i < src.cloud.size(); i += 11) {
    EXPECT_NEAR(d->cloud.points[i].x, src.cloud.points[i].x, 1e-4);
    EXPECT_NEAR(d->cloud.points[i].z, src.cloud.points[i].z, 1e-4);
  }
  const Pose want = pose_from(src.side["gripper_pose"]);
  EXPECT_NEAR(d->summary.gripper_pose.position.x, want.position.x, 1e-6);
  EXPECT_NEAR(d->summary.gripper_pose.position.z, want.position.z, 1e-6);
  EXPECT_EQ(d->summary.label, src.label);
  EXPECT_EQ(d->left_finger.values.size(),
            src.side.value("finger_pressures", Json::object()).value("left", Json::array()).size());
}

// ---------------------------------------------------------------- register

TEST_F(LearnData, RegisterRecoversTheTrueTransformAndWritesTheMergedCloud) {
  // two views of the hammer (no symmetry: the true transform is the only
  // right one) that the library registers right by the strict truth test:
  // the command must print that registration, in the right direction
  const Recorded* a = nullptr;
  const Recorded* b = nullptr;
  for (const Recorded& x : *recorded_)
    for (const Recorded& y : *recorded_) {
      if (a || &x == &y || x.object != y.object || x.object != "hammer") continue;
      auto px = learning::prepare_cloud(x.cloud);
      auto py = learning::prepare_cloud(y.cloud);
      if (!px || !py) continue;
      auto reg = learning::register_clouds(*px, *py);
      if (reg && reg->ok &&
          learning::merge_matches_truth(*py, reg->target_to_base, to_isometry(x.object_pose),
                                        to_isometry(y.object_pose), trials::symmetry_of("hammer")))
        a = &x, b = &y;
    }
  ASSERT_TRUE(a && b) << "no hammer pair the library registers right";
  put(dir_ / "a.pcd", encode_pcd_binary(a->cloud));
  put(dir_ / "b.pcd", encode_pcd_binary(b->cloud));
  const std::string merged = (dir_ / "merged.pcd").string();
  CliRun r = learn({"register", (dir_ / "a.pcd").string(), (dir_ / "b.pcd").string(), "--json",
                    "--out", merged});
  ASSERT_EQ(r.code, 0) << r.err;
  const Json j = Json::parse(r.out);
  ASSERT_TRUE(j["ok"].get<bool>()) << r.out;
  const Eigen::Isometry3d truth =
      to_isometry(a->object_pose) * to_isometry(b->object_pose).inverse();
  const Json& t = j["target_to_base"];
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = t["matrix"][i].get<double>();
  Eigen::Isometry3d est(m);
  // compare where both move the target's centroid
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const ColoredPoint& p : b->cloud.points) c += Eigen::Vector3d(p.x, p.y, p.z);
  c /= static_cast<double>(b->cloud.size());
  EXPECT_LT((est * c - truth * c).norm(), 0.01) << r.out;
  EXPECT_NEAR(t["position"]["x"].get<double>(), m(0, 3), 1e-12);
  EXPECT_EQ(j["metrics"].size(), 7u);
  EXPECT_GT(j["metrics"]["overlap"].get<double>(), 0.3);
  EXPECT_EQ(j["decision"]["source"], "threshold rule (no --tree or --db given)");
  EXPECT_TRUE(j.contains("stop_reason") && j.contains("fitness") && j.contains("inlier_rmse"));
  auto mc = decode_pcd(slurp(merged));
  ASSERT_TRUE(mc.ok());
  EXPECT_GT(mc->size(), a->cloud.size() / 4);

  // text output: the 4x4, the quaternion, the seven metrics, the verdict and its source
  r = learn({"register", (dir_ / "a.pcd").string(), (dir_ / "b.pcd").string(), "--db", src_->path});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("quaternion w x y z"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("colour_dev_diff"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("has no trained tree"), std::string::npos) << r.out;

  // bad inputs name the file
  put(dir_ / "junk.pcd", "VERSION 0.7\nFIELDS x y\n");
  r = learn({"register", (dir_ / "a.pcd").string(), (dir_ / "junk.pcd").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("junk.pcd"), std::string::npos) << r.err;
  r = learn({"register", (dir_ / "a.pcd").string(), (dir_ / "missing.pcd").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no such file"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("missing.pcd"), std::string::npos) << r.err;
  r = learn({"register", (dir_ / "a.pcd").string()});
  EXPECT_EQ(r.code, 2);
  put(dir_ / "tree.json", "{\"not\": \"a tree\"}");
  r = learn({"register", (dir_ / "a.pcd").string(), (dir_ / "b.pcd").string(), "--tree",
             (dir_ / "tree.json").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("not a merge tree"), std::string::npos) << r.err;
}

// ------------------------------------------------- snapshot truth + clusters

TEST_F(LearnData, SnapshotTruthBesideThePcdAndRecognitionClusterByCluster) {
  // GRASPLAB_BIN names another build's binary (the sanitizer stage uses the
  // normal build's, so it need not compile the whole server under ASan)
  const char* env_bin = std::getenv("GRASPLAB_BIN");
  const fs::path bin = env_bin != nullptr && *env_bin != '\0'
                           ? fs::path(env_bin)
                           : fs::path(GRASPLAB_BINARY_DIR) / "server" / "grasplab";
  ASSERT_TRUE(fs::exists(bin)) << bin << " is not built (target grasplab)";
  const fs::path pcd = dir_ / "scene.pcd";
  auto [c, o] =
      shell(bin.string() + " sim snapshot --seed 7 --objects properties --clouds " + pcd.string());
  ASSERT_EQ(c, 0) << o;
  const Json truth = Json::parse(slurp(dir_ / "scene.json"));
  EXPECT_EQ(truth["frame"], "base_link");
  EXPECT_EQ(truth["cloud"], "scene.pcd");
  ASSERT_GE(truth["clusters"].size(), 2u);
  std::map<int, std::string> want;  // cluster -> object label
  for (const Json& k : truth["clusters"]) {
    if (k["object"].is_null()) continue;
    want[k["label"].get<int>()] = k["object_label"].get<std::string>();
    const Json& q = k["pose"]["orientation"];
    EXPECT_NEAR(q["w"].get<double>() * q["w"].get<double>() +
                    q["z"].get<double>() * q["z"].get<double>() +
                    q["x"].get<double>() * q["x"].get<double>() +
                    q["y"].get<double>() * q["y"].get<double>(),
                1.0, 1e-6);
  }
  ASSERT_GE(want.size(), 2u);
  // models of the five objects from the shared data set
  trials::testing::TempDb db;
  db.store.reset();
  fs::copy_file(src_->path, db.path, fs::copy_options::overwrite_existing);
  CliRun r = learn({"build-models", "--db", db.path});
  ASSERT_EQ(r.code, 0) << r.err;
  r = learn({"recognise", "--db", db.path, pcd.string(), "--json", "--min-points", "30"});
  const Json j = Json::parse(r.out);
  ASSERT_EQ(j["results"].size(), truth["clusters"].size()) << "one answer per cluster";
  int right = 0, refused = 0;
  for (const Json& q : j["results"]) {
    ASSERT_FALSE(q["cluster"].is_null());
    const std::string status = q["status"];
    EXPECT_TRUE(status == "recognised" || status == "unknown" || status == "refused");
    if (status == "refused") {
      ++refused;
      EXPECT_FALSE(q["reason"].get<std::string>().empty());
    }
    const int k = q["cluster"].get<int>();
    if (status == "recognised" && want.count(k) && q["label"] == want[k]) ++right;
  }
  EXPECT_EQ(r.code, refused > 0 ? 1 : 0);
  EXPECT_GE(right, static_cast<int>(want.size()) / 2) << r.out;
  // text output names the cluster
  r = learn({"recognise", "--db", db.path, "--cloud", pcd.string()});
  EXPECT_NE(r.out.find("scene.pcd cluster 1:"), std::string::npos) << r.out;
}

// ------------------------------------------------- generate on imported meshes

TEST_F(LearnData, GenerateOnAnImportedMeshObjectRecordsItsName) {
  // a 4 x 6 x 8 cm box with per-vertex colours, as a researcher's OBJ
  std::string obj;
  for (int i = 0; i < 8; ++i)
    obj += "v " + std::to_string(i & 1 ? 4 : 0) + " " + std::to_string(i & 2 ? 6 : 0) + " " +
           std::to_string(i & 4 ? 8 : 0) + (i < 4 ? " 0.9 0.2 0.1\n" : " 0.1 0.3 0.9\n");
  obj += "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
  put(dir_ / "block.obj", obj);
  put(dir_ / "block.json",
      R"({"name": "red_block", "label": "red block", "visual": "block.obj", "scale": 0.01,
          "mass": 0.1})");
  trials::testing::TempDb db;
  db.store.reset();
  CliRun r = learn({"generate", "--db", db.path, "--object-file", (dir_ / "block.json").string(),
                    "--views", "3", "--attempts", "3", "--no-images"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("simulated crowd (red_block)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("red_block"), std::string::npos);
  auto s = storage::open_store("sqlite:" + db.path);
  ASSERT_TRUE(s.ok());
  auto list = (*s)->demonstrations().list({});
  ASSERT_TRUE(list.ok());
  ASSERT_GE(list->size(), 1u) << r.out;
  for (const auto& d : *list) {
    EXPECT_EQ(d.label, "red block");
    auto t = (*s)->demonstrations().ground_truth(d.id);
    ASSERT_TRUE(t.ok());
    EXPECT_EQ(t->object_name, "red_block");
  }
  s.value().reset();
  r = learn({"build-models", "--db", db.path});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("models from"), std::string::npos);
  // grasp training places the imported object in its simulated trials
  r = learn({"train-grasps", "--db", db.path, "--object-file", (dir_ / "block.json").string(),
             "--trials", "4", "--max-grasps", "2"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("object red_block"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find(" - "), std::string::npos) << "no model was left untrained: " << r.out;
  // a bad description names the file
  put(dir_ / "bad.json", R"({"name": "x", "visual": "none.obj", "mass": 0.1})");
  r = learn({"generate", "--db", db.path, "--object-file", (dir_ / "bad.json").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("bad.json"), std::string::npos) << r.err;
}

// ------------------------------------------------- a library object set

TEST(CliLearnData, GenerateAndTrainOnALibraryObjectSet) {
  trials::testing::TempDb db;
  {
    auto in = trials::intake_object(grasplab::testing::textured_box("crate", 0.05, 0.05, 0.09));
    ASSERT_TRUE(in.ok()) << in.error().to_string();
    auto added = db.store->objects().add_object(in->object);
    ASSERT_TRUE(added.ok());
    storage::NewObjectSet ns;
    ns.name = "crates and balls";
    ns.members.push_back({.object_id = added->id});
    ns.members.push_back({.builtin = "ball"});
    ASSERT_TRUE(db.store->objects().create_set(ns).ok());
  }
  db.store.reset();
  CliRun r = learn({"generate", "--db", db.path, "--object-set", "crates and balls", "--views", "3",
                    "--attempts", "4", "--no-images", "--profile", "expert"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("set crates and balls"), std::string::npos) << r.out;
  std::map<std::string, int> per_object;
  {
    auto s = storage::open_store("sqlite:" + db.path);
    ASSERT_TRUE(s.ok());
    auto list = (*s)->demonstrations().list({});
    ASSERT_TRUE(list.ok());
    for (const auto& d : *list) {
      auto t = (*s)->demonstrations().ground_truth(d.id);
      ASSERT_TRUE(t.ok());
      ++per_object[t->object_name];
    }
  }
  EXPECT_GE(per_object["crate"], 2) << r.out;
  EXPECT_GE(per_object["ball"], 2) << r.out;
  EXPECT_EQ(per_object.size(), 2u);
  ASSERT_EQ(learn({"build-models", "--db", db.path}).code, 0);
  // grasp trials of the crate's model run in the simulator on the library object
  r = learn({"train-grasps", "--db", db.path, "--object-set", "crates and balls", "--label",
             "crate", "--trials", "12", "--max-grasps", "4"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("object crate"), std::string::npos) << r.out;
  // errors: an unknown set, and --objects beside --object-set
  r = learn({"generate", "--db", db.path, "--object-set", "nothing like it"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("'nothing like it'"), std::string::npos) << r.err;
  r = learn({"generate", "--db", db.path, "--object-set", "crates and balls", "--objects", "10"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("not both"), std::string::npos) << r.err;
}

// A library set that asks for varied poses, through generate and evaluate:
// the simulated demonstrations show the 5 x 5 x 9 cm crate lying on its
// sides as well as standing, and `learn evaluate --object-set` reports the
// set's own sections (recognition, fresh scenes, grasp trials) in place of
// the 10 built-in objects.
TEST(CliLearnData, EvaluateOnALibrarySetWithVariedPoses) {
  trials::testing::TempDb db;
  {
    auto in = trials::intake_object(
        grasplab::testing::textured_box("crate", 0.05, 0.05, 0.09, R"(, "resting": "faces")"));
    ASSERT_TRUE(in.ok()) << in.error().to_string();
    auto added = db.store->objects().add_object(in->object);
    ASSERT_TRUE(added.ok());
    storage::NewObjectSet ns;
    ns.name = "lying crates";
    ns.varied_poses = true;
    ns.members.push_back({.object_id = added->id});
    ns.members.push_back({.builtin = "ball"});
    ASSERT_TRUE(db.store->objects().create_set(ns).ok());
  }
  db.store.reset();
  CliRun r = learn({"generate", "--db", db.path, "--object-set", "lying crates", "--views", "6",
                    "--attempts", "4", "--no-images", "--mislabel-rate", "0"});
  ASSERT_EQ(r.code, 0) << r.err;
  int standing = 0, lying = 0;
  {
    auto s = storage::open_store("sqlite:" + db.path);
    ASSERT_TRUE(s.ok());
    auto list = (*s)->demonstrations().list({});
    ASSERT_TRUE(list.ok());
    for (const auto& d : *list) {
      auto t = (*s)->demonstrations().ground_truth(d.id);
      ASSERT_TRUE(t.ok());
      if (t->object_name != "crate") continue;
      // the crate's long axis (object z) against the table's up
      const double up = (to_isometry(t->object_pose).linear() * Eigen::Vector3d::UnitZ()).z();
      (std::abs(up) > 0.9 ? standing : lying) += 1;
    }
  }
  EXPECT_GE(lying, 1) << "standing " << standing << "\n" << r.out;
  EXPECT_GE(standing + lying, 3) << r.out;

  const fs::path out = fs::path(db.path).parent_path() / "report";
  r = learn({"evaluate",
             "--db",
             db.path,
             "--out",
             out.string(),
             "--object-set",
             "lying crates",
             "--iterations",
             "1",
             "--folds",
             "2",
             "--max-pairs",
             "20",
             "--similar-pairs",
             "4",
             "--max-grasps",
             "2",
             "--training-trials",
             "6",
             "--eval-trials",
             "2"});
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("recognition on fresh scenes, set lying crates (label)"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("grasp success, crowd"), std::string::npos) << r.out;
  std::ifstream f(out / "report.md");
  const std::string report((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(report.find("### Object set lying crates (Fig. 14, 15)"), std::string::npos) << report;
  EXPECT_NE(report.find("| crate |"), std::string::npos) << report;
  EXPECT_EQ(report.find("29 objects"), std::string::npos) << report;  // not asked for
  // an unknown set is refused before anything runs
  r = learn({"evaluate", "--db", db.path, "--out", out.string(), "--object-set", "no such set"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no such set"), std::string::npos) << r.err;
}

// ------------------------------------------------- the scanned assets (optional)

TEST_F(LearnData, ScannedLemonWhenTheSharedAssetsArePresent) {
  const fs::path lemon =
      fs::path(GRASPLAB_SOURCE_DIR) / ".." / "shared" / "assets" / "objects" / "ycb_lemon";
  if (!fs::exists(lemon / "textured.obj"))
    GTEST_SKIP() << "no ../shared/assets/objects/ycb_lemon beside the source tree: the "
                    "scanned-object case is skipped";
  // the description lives in the temp dir; its mesh paths point at the assets
  put(dir_ / "lemon.json", Json{{"name", "ycb_lemon"},
                                {"label", "lemon"},
                                {"visual", fs::absolute(lemon / "textured.obj").string()},
                                {"collision", fs::absolute(lemon / "collision.obj").string()},
                                {"mass", 0.05}}
                               .dump());
  trials::testing::TempDb db;
  db.store.reset();
  CliRun r = learn({"generate", "--db", db.path, "--object-file", (dir_ / "lemon.json").string(),
                    "--views", "3", "--attempts", "3", "--no-images"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("ycb_lemon"), std::string::npos) << r.out;
  {
    auto s = storage::open_store("sqlite:" + db.path);
    ASSERT_TRUE(s.ok());
    auto list = (*s)->demonstrations().list({});
    ASSERT_TRUE(list.ok());
    ASSERT_GE(list->size(), 1u) << r.out;
    auto t = (*s)->demonstrations().ground_truth(list->front().id);
    ASSERT_TRUE(t.ok());
    EXPECT_EQ(t->object_name, "ycb_lemon");
  }
  r = learn({"build-models", "--db", db.path});
  ASSERT_EQ(r.code, 0) << r.err;
}

TEST(CliLearnData, UsageErrors) {
  CliRun r = learn({"recognise", "--db", "x.db", "--clouds", "/nonexistent-dir"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no directory"), std::string::npos) << r.err;
  r = learn({"export-models", "--db", "x.db"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--out DIR is required"), std::string::npos);
  r = learn({"register", "a.pcd", "b.pcd", "c.pcd"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("at most 2 file arguments"), std::string::npos) << r.err;
  r = learn({"register", "a.pcd", "b.pcd", "--tree", "t.json", "--db", "x.db"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("not both"), std::string::npos);
  r = learn({"build-models", "stray"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unexpected argument 'stray'"), std::string::npos);
  for (const char* sub : {"register", "import", "export-models"}) {
    r = learn({sub, "--help"});
    EXPECT_EQ(r.code, 0) << sub;
    EXPECT_NE(r.out.find(std::string("usage: grasplab learn ") + sub), std::string::npos);
  }
  EXPECT_FALSE(fs::exists("x.db"));
}

}  // namespace
}  // namespace grasplab::cli
