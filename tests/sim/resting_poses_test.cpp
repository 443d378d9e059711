// Resting poses: stable poses from drop tests in the lab's Bullet world, and
// scenes that lay each object as it declares (EnvironmentConfig::varied_poses)
// while the default scene stays exactly as it was.
#include "grasplab/sim/resting_poses.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/sim/mesh_builder.hpp"
#include "grasplab/sim/mesh_import.hpp"
#include "grasplab/sim/object_catalog.hpp"

namespace grasplab::sim {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = 3.14159265358979323846 / 180;

Eigen::Isometry3d at(double x, double y, double z) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

// A plain box sx x sy x sz (metres), object frame at its bottom centre.
ObjectSpec box_object(const std::string& name, double sx, double sy, double sz, double mass) {
  PartSpec p;
  p.name = name;
  p.mass = mass;
  const Eigen::Vector3d half(sx / 2, sy / 2, sz / 2);
  append_box(p.visual, half, at(0, 0, sz / 2), {200, 120, 60});
  CollisionShape s;
  s.kind = ShapeKind::kBox;
  s.half_extents = from_eigen(half);
  s.local = to_pose(at(0, 0, sz / 2));
  p.shapes.push_back(s);
  ObjectSpec o;
  o.name = o.label = name;
  o.parts.push_back(std::move(p));
  return o;
}

// A plain cylinder (a can), radius r, height h, standing on its base.
ObjectSpec can_object(double r, double h) {
  PartSpec p;
  p.name = "can";
  p.mass = 0.3;
  append_cylinder(p.visual, r, h, at(0, 0, h / 2), {180, 30, 30});
  CollisionShape s;
  s.kind = ShapeKind::kCylinder;
  s.radius = r;
  s.height = h;
  s.local = to_pose(at(0, 0, h / 2));
  p.shapes.push_back(s);
  ObjectSpec o;
  o.name = o.label = "can";
  o.parts.push_back(std::move(p));
  o.resting = RestingMode::kUpright;
  return o;
}

// Which object axis (0 x, 1 y, 2 z) an up-vector lies along within 10
// degrees, -1 if none.
int axis_of(const Eigen::Vector3d& up) {
  for (int k = 0; k < 3; ++k)
    if (std::abs(up[k]) > std::cos(10 * kDeg)) return k;
  return -1;
}

std::unique_ptr<Environment> varied_scene(std::uint64_t seed, std::vector<ObjectSpec> objects) {
  EnvironmentConfig c;
  c.seed = seed;
  c.varied_poses = true;
  c.objects = std::move(objects);
  Result<std::unique_ptr<Environment>> env = Environment::create(c);
  EXPECT_TRUE(env.ok()) << (env.ok() ? "" : env.error().to_string());
  return env.ok() ? std::move(env.value()) : nullptr;
}

// The object's up in its own frame (world +z seen from the object).
Eigen::Vector3d up_of(const ObjectState& s) {
  return to_isometry(s.pose).linear().transpose() * Eigen::Vector3d::UnitZ();
}

TEST(StablePoses, ABoxLiesOnItsThreeFacePairsTheBiggestMostOften) {
  const ObjectSpec box = box_object("box", 0.10, 0.06, 0.02, 0.2);
  Result<StablePoseSet> set = compute_stable_poses(box);
  ASSERT_TRUE(set.ok()) << set.error().to_string();
  EXPECT_EQ(set->drops, 48);
  EXPECT_GE(set->settled, 44) << "a plain box comes to rest nearly every time";
  double total = 0;
  double per_axis[3] = {0, 0, 0};
  std::set<int> axes;
  for (const StablePose& p : set->poses) {
    const int k = axis_of(p.up_in_object);
    ASSERT_GE(k, 0) << "a box only rests on a face, not on up = " << p.up_in_object.transpose();
    axes.insert(k);
    per_axis[k] += p.probability;
    total += p.probability;
    // the tilt turns the pose's up-vector onto the surface's up
    EXPECT_LT(((p.tilt * p.up_in_object) - Eigen::Vector3d::UnitZ()).norm(), 1e-9);
    // lying on a face its height is the box's extent along that axis
    const double extent[3] = {0.10, 0.06, 0.02};
    EXPECT_NEAR(p.height, extent[k], 0.004) << "axis " << k;
  }
  EXPECT_NEAR(total, 1.0, 1e-9);
  EXPECT_LE(set->poses.size(), 6u) << "one pose per face at most";
  EXPECT_EQ(axes.size(), 3u) << "lying flat, on its long side and on its end";
  // the biggest face (10 x 6 cm, up = +-z) most often, then the long side
  EXPECT_EQ(axis_of(set->poses.front().up_in_object), 2);
  EXPECT_GT(per_axis[2], 0.5);
  EXPECT_GT(per_axis[2], per_axis[1]);
  EXPECT_GT(per_axis[1], per_axis[0]);
  // both faces of the biggest pair
  int z_faces = 0;
  for (const StablePose& p : set->poses) z_faces += axis_of(p.up_in_object) == 2;
  EXPECT_EQ(z_faces, 2);
}

TEST(StablePoses, TheSameSeedGivesTheSamePosesAndTheCacheComputesOnce) {
  ObjectSpec box = box_object("det_box", 0.08, 0.05, 0.03, 0.2);
  DropTestOptions o;
  o.drops = 16;
  o.seed = 5;
  Result<StablePoseSet> a = compute_stable_poses(box, o), b = compute_stable_poses(box, o);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->poses.size(), b->poses.size());
  EXPECT_EQ(a->settled, b->settled);
  for (std::size_t i = 0; i < a->poses.size(); ++i) {
    EXPECT_EQ(a->poses[i].count, b->poses[i].count);
    EXPECT_EQ(a->poses[i].up_in_object, b->poses[i].up_in_object);
  }
  // cached: the second request does not drop the box again
  const std::uint64_t before = stable_pose_computations();
  Result<std::shared_ptr<const StablePoseSet>> c1 = stable_poses(box, o);
  ASSERT_TRUE(c1.ok());
  EXPECT_EQ(stable_pose_computations(), before + 1);
  Result<std::shared_ptr<const StablePoseSet>> c2 = stable_poses(box, o);
  ASSERT_TRUE(c2.ok());
  EXPECT_EQ(stable_pose_computations(), before + 1);
  EXPECT_EQ(c1->get(), c2->get());
  EXPECT_EQ((*c1)->poses.size(), a->poses.size());
  // a changed object (same name) is a new entry
  box.parts[0].shapes[0].half_extents.z = 0.02;
  ASSERT_TRUE(stable_poses(box, o).ok());
  EXPECT_EQ(stable_pose_computations(), before + 2);
}

TEST(StablePoses, OptionsOutOfRangeAreErrorsNamingTheField) {
  const ObjectSpec box = box_object("b", 0.05, 0.05, 0.05, 0.1);
  DropTestOptions o;
  o.drops = 500;
  Result<StablePoseSet> r = compute_stable_poses(box, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "drops");
  o = {};
  o.settle_seconds = 60;
  EXPECT_EQ(compute_stable_poses(box, o).error().field, "settle_seconds");
  ObjectSpec empty;
  empty.name = "nothing";
  EXPECT_EQ(compute_stable_poses(empty).error().field, "parts");
}

TEST(StablePoses, ADroppedBoxSettlesAtRestOnAFace) {
  const ObjectSpec box = box_object("box", 0.10, 0.06, 0.02, 0.2);
  std::mt19937_64 rng(3);
  for (int i = 0; i < 4; ++i) {
    const SettledDrop d = drop_and_settle(box, random_orientation(rng), 4.0);
    ASSERT_TRUE(d.at_rest) << "drop " << i;
    const Eigen::Vector3d up = d.pose.linear().transpose() * Eigen::Vector3d::UnitZ();
    const int k = axis_of(up);
    ASSERT_GE(k, 0) << up.transpose();
    // on the surface: its origin (bottom centre when upright) sits half its
    // thickness along that axis below the centre
    const double half[3] = {0.05, 0.03, 0.01};
    const Eigen::Vector3d centre = d.pose * Eigen::Vector3d(0, 0, 0.01);
    EXPECT_NEAR(centre.z(), half[k], 0.003) << "drop " << i;
    // its tilt leaves only a turn about the vertical
    const Eigen::Quaterniond q(d.pose.linear());
    const Eigen::Matrix3d yaw = q.toRotationMatrix() * tilt_of(q).toRotationMatrix().transpose();
    EXPECT_NEAR(yaw(2, 2), 1.0, 1e-9);
  }
}

TEST(VariedPoses, UprightObjectsAlwaysStandOnTheirBase) {
  ObjectSpec cup;
  for (ObjectSpec& o : default_objects())
    if (o.name == "cup") cup = o;
  ASSERT_EQ(cup.resting, RestingMode::kUpright);
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    auto env = varied_scene(seed, {can_object(0.035, 0.12), cup});
    ASSERT_TRUE(env);
    for (const ObjectState& s : env->objects()) {
      EXPECT_GT(up_of(s).z(), std::cos(3 * kDeg)) << s.name << " seed " << seed;
      EXPECT_TRUE(s.on_table) << s.name;
    }
  }
}

TEST(VariedPoses, FacesObjectsLieOnDifferentFacesAcrossScenes) {
  ObjectSpec box = box_object("brick", 0.10, 0.06, 0.02, 0.2);
  box.resting = RestingMode::kFaces;
  std::set<int> faces;  // signed axis: +-1 x, +-2 y, +-3 z
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    auto env = varied_scene(seed, {box});
    ASSERT_TRUE(env);
    const ObjectState s = env->objects()[0];
    EXPECT_TRUE(s.on_table);
    const Eigen::Vector3d up = up_of(s);
    const int k = axis_of(up);
    ASSERT_GE(k, 0) << "seed " << seed << " up " << up.transpose();
    faces.insert((k + 1) * (up[k] > 0 ? 1 : -1));
  }
  // flat on either face at the least: views differ by more than a yaw
  EXPECT_TRUE(faces.count(3) && faces.count(-3)) << faces.size();
}

TEST(VariedPoses, FreeObjectsSettleAndRestOnTheTable) {
  ObjectSpec brick = box_object("brick", 0.10, 0.06, 0.02, 0.2);
  brick.resting = RestingMode::kFree;
  std::vector<ObjectSpec> objects = {brick};
  for (ObjectSpec& o : default_objects())
    if (o.name == "ball" || o.name == "bone" || o.name == "duck") {
      o.resting = RestingMode::kFree;
      objects.push_back(o);
    }
  ASSERT_EQ(objects.size(), 4u);
  const TableGeometry table;
  for (std::uint64_t seed : {3, 8}) {
    auto env = varied_scene(seed, objects);
    ASSERT_TRUE(env);
    env->step(1.0);
    const std::vector<ObjectState> before = env->objects();
    env->step(1.0);
    const std::vector<ObjectState> after = env->objects();
    for (std::size_t i = 0; i < after.size(); ++i) {
      const ObjectState& s = after[i];
      EXPECT_TRUE(s.on_table) << s.name << " seed " << seed;
      EXPECT_GE(s.section, 0) << s.name;
      EXPECT_TRUE(table.over_table(s.pose.position.x, s.pose.position.y)) << s.name;
      EXPECT_LT(s.pose.position.z, table.top_z + 0.1) << s.name;
      // at rest: a further second moves it by less than 2 mm
      const double moved = (to_eigen(s.pose.position) - to_eigen(before[i].pose.position)).norm();
      EXPECT_LT(moved, 0.002) << s.name << " seed " << seed;
    }
  }
}

TEST(VariedPoses, TheSameSeedGivesTheSameScene) {
  std::vector<ObjectSpec> objects = default_objects();
  auto a = varied_scene(21, objects), b = varied_scene(21, objects), c = varied_scene(22, objects);
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(a->save_state(), b->save_state());
  EXPECT_NE(a->save_state(), c->save_state());
}

TEST(VariedPoses, PlacementRulesHoldForTheChosenPoses) {
  // all fourteen generated objects: each on the table in a section
  auto env = varied_scene(5, all_generated_objects());
  ASSERT_TRUE(env);
  for (const ObjectState& o : env->objects()) {
    EXPECT_TRUE(o.on_table) << o.name;
    EXPECT_GE(o.section, 0) << o.name;
  }
  // the paper's ten, varied: apart and every object seen, one cluster each
  for (std::uint64_t seed : {5, 9}) {
    auto ten = varied_scene(seed, default_objects());
    ASSERT_TRUE(ten);
    const std::vector<ObjectState> objs = ten->objects();
    for (std::size_t i = 0; i < objs.size(); ++i)
      for (std::size_t j = i + 1; j < objs.size(); ++j) {
        const double d = std::hypot(objs[i].pose.position.x - objs[j].pose.position.x,
                                    objs[i].pose.position.y - objs[j].pose.position.y);
        EXPECT_GT(d, 0.04) << objs[i].name << " vs " << objs[j].name << " seed " << seed;
      }
    Result<std::vector<ObjectCluster>> clusters = ten->segment_objects();
    ASSERT_TRUE(clusters.ok()) << clusters.error().to_string();
    std::set<std::string> seen;
    for (const ObjectCluster& c : *clusters) seen.insert(c.truth_object);
    for (const ObjectState& o : objs)
      EXPECT_TRUE(seen.count(o.name))
          << o.name << " not seen (seed " << seed << "), up " << up_of(o).transpose();
  }
}

// The default scene keeps the poses it had before resting modes existed:
// seed 7's numbers as the build before this change placed them.
TEST(DefaultScene, KeepsItsPosesWhateverTheObjectsDeclare) {
  const std::uint64_t computations = stable_pose_computations();
  EnvironmentConfig plain;
  plain.seed = 7;
  Result<std::unique_ptr<Environment>> a = Environment::create(plain);
  ASSERT_TRUE(a.ok());
  // x y z (m), qw qx qy qz of each object, as the build before resting
  // modes placed them (set 0: seed 7, default objects; set 1: seed 5, all
  // generated objects, the property objects' rows)
  struct Recorded {
    int set;
    const char* name;
    double v[7];
  };
  const Recorded recorded[] = {
      {0,
       "bowl",
       {0.761486482, -0.399547212, 0.701422188, -0.415182825, -0.000000262, -0.000000036,
        0.909737996}},
      {0,
       "cup",
       {0.404321487, -0.310413340, 0.700099864, 0.825992433, 0.000000420, 0.000000550,
        -0.563681204}},
      {0,
       "book",
       {0.408979923, 0.081428960, 0.699999917, 0.984412574, -0.000000002, 0.000000000,
        0.175874625}},
      {0,
       "dragon",
       {0.528847859, -0.191515153, 0.699001739, 0.502957319, -0.008368211, 0.016799632,
        0.864107447}},
      {0,
       "duck",
       {0.500296010, 0.379079303, 0.700800432, -0.179195212, 0.000008694, -0.000043958,
        0.983813536}},
      {0,
       "phone",
       {0.786630452, 0.057849281, 0.711999911, 0.000000001, 0.959315881, -0.282334979,
        -0.000000002}},
      {0,
       "truck",
       {0.711380287, -0.101323349, 0.699971672, 0.637955374, 0.000134854, 0.000176920,
        -0.770073302}},
      {0,
       "basket",
       {0.673057558, 0.255745025, 0.699999863, 0.954688198, 0.000000011, -0.000000026,
        0.297607871}},
      {0,
       "bone",
       {0.391943855, 0.271560416, 0.699999935, 0.897515496, 0.000000544, -0.000000132,
        -0.440982918}},
      {0,
       "ball",
       {0.576958477, 0.031333704, 0.699999900, 0.800675023, 0.000000000, -0.000000000,
        0.599098912}},
      {1,
       "bottle",
       {0.788230626, -0.281674355, 0.699999979, 0.616776941, -0.000009149, -0.000003145,
        -0.787137983}},
      {1,
       "hammer",
       {0.485013564, -0.352665625, 0.699158197, 0.983965451, -0.000688544, -0.003799094,
        -0.178317367}},
      {1,
       "toy",
       {0.375250257, -0.147532985, 0.700000354, 0.942055188, -0.000002677, -0.000016500,
        -0.335457929}},
      {1,
       "flower",
       {0.355013826, 0.188763863, 0.699999884, 0.719022900, -0.000067705, -0.000068288,
        -0.694986374}},
  };
  EnvironmentConfig all = plain;
  all.seed = 5;
  all.objects = all_generated_objects();
  Result<std::unique_ptr<Environment>> a5 = Environment::create(all);
  ASSERT_TRUE(a5.ok());
  const std::vector<ObjectState> now[2] = {(*a)->objects(), (*a5)->objects()};
  int checked = 0;
  for (const Recorded& r : recorded)
    for (const ObjectState& s : now[r.set])
      if (s.name == r.name) {
        const double v[7] = {s.pose.position.x,    s.pose.position.y,    s.pose.position.z,
                             s.pose.orientation.w, s.pose.orientation.x, s.pose.orientation.y,
                             s.pose.orientation.z};
        for (int k = 0; k < 7; ++k) EXPECT_NEAR(v[k], r.v[k], 1e-6) << r.name << " [" << k << "]";
        ++checked;
      }
  EXPECT_EQ(checked, 14);
  // the flag off ignores what the objects declare
  EnvironmentConfig declared = plain;
  declared.objects = default_objects();
  for (ObjectSpec& o : declared.objects)
    o.resting = o.name == "ball" ? RestingMode::kFree : RestingMode::kFaces;
  Result<std::unique_ptr<Environment>> b = Environment::create(declared);
  ASSERT_TRUE(b.ok());
  EXPECT_EQ((*a)->save_state(), (*b)->save_state());
  // and never drops anything
  EXPECT_EQ(stable_pose_computations(), computations);
}

TEST(DefaultScene, BuiltInObjectsDeclareHowTheyLie) {
  std::map<std::string, RestingMode> want = {
      {"book", RestingMode::kFaces},     {"phone", RestingMode::kFaces},
      {"cup", RestingMode::kUpright},    {"bowl", RestingMode::kUpright},
      {"basket", RestingMode::kUpright}, {"ball", RestingMode::kFree}};
  for (const ObjectSpec& o : all_generated_objects())
    if (want.count(o.name)) {
      EXPECT_EQ(o.resting, want[o.name]) << o.name;
    }
}

class RestingDescription : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("grasplab_resting_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    // a 10 x 6 x 2 cm box
    std::string s;
    for (int i = 0; i < 8; ++i)
      s += "v " + std::to_string(i & 1 ? 0.1 : 0) + " " + std::to_string(i & 2 ? 0.06 : 0) + " " +
           std::to_string(i & 4 ? 0.02 : 0) + "\n";
    s += "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
    std::ofstream(dir_ / "box.obj") << s;
  }
  void TearDown() override { fs::remove_all(dir_); }
  Result<ObjectSpec> load(const std::string& resting_json) {
    std::ofstream(dir_ / "box.json", std::ios::trunc)
        << R"({"name": "box", "visual": "box.obj", "mass": 0.2)"
        << (resting_json.empty() ? "" : ", \"resting\": " + resting_json) << "}";
    return load_object_description(dir_ / "box.json");
  }
  fs::path dir_;
};

TEST_F(RestingDescription, IsReadAndDefaultsToUpright) {
  Result<ObjectSpec> plain = load("");
  ASSERT_TRUE(plain.ok()) << plain.error().to_string();
  EXPECT_EQ(plain->resting, RestingMode::kUpright);
  for (RestingMode m : {RestingMode::kUpright, RestingMode::kFaces, RestingMode::kFree}) {
    Result<ObjectSpec> r = load(std::string("\"") + to_string(m) + "\"");
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    EXPECT_EQ(r->resting, m);
  }
  // an imported box declared "faces" lies on its faces in a varied scene
  Result<ObjectSpec> faces = load("\"faces\"");
  ASSERT_TRUE(faces.ok());
  Result<std::shared_ptr<const StablePoseSet>> set = stable_poses(*faces);
  ASSERT_TRUE(set.ok()) << set.error().to_string();
  EXPECT_EQ(axis_of((*set)->poses.front().up_in_object), 2);
}

TEST_F(RestingDescription, ABadValueIsAnErrorNamingTheField) {
  for (const std::string bad : {"\"sideways\"", "\"Faces\"", "3", "[\"faces\"]", "null"}) {
    Result<ObjectSpec> r = load(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().code, "invalid_argument") << bad;
    EXPECT_EQ(r.error().field, "resting") << bad;
    EXPECT_NE(r.error().message.find("box.json"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("upright, faces, free"), std::string::npos)
        << r.error().message;
  }
}

}  // namespace
}  // namespace grasplab::sim
