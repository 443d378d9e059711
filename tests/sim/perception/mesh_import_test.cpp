// Mesh import from files the test writes itself, plus the real scanned
// objects in ../shared/assets when that folder exists.
#include "grasplab/sim/mesh_import.hpp"

#include <gtest/gtest.h>
#include <png.h>

#include <unistd.h>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include <Eigen/Core>

#include "grasplab/sim/jpeg.hpp"
#include "grasplab/sim/renderer.hpp"

namespace grasplab::sim {
namespace {

namespace fs = std::filesystem;

class MeshImport : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("grasplab_mesh_import_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name, std::ios::binary) << text;
    return dir_ / name;
  }
  fs::path dir_;
};

struct Box3 {
  Eigen::Vector3f lo{1e9f, 1e9f, 1e9f}, hi{-1e9f, -1e9f, -1e9f};
  Eigen::Vector3f size() const { return hi - lo; }
};
Box3 bounds(const Mesh& m) {
  Box3 b;
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    const Eigen::Vector3f p(&m.positions[3 * v]);
    b.lo = b.lo.cwiseMin(p);
    b.hi = b.hi.cwiseMax(p);
  }
  return b;
}

// a box [0,sx] x [0,sy] x [0,sz] as OBJ with per-vertex colours (r g b after x y z)
std::string obj_box(double sx, double sy, double sz, bool colours) {
  std::string s;
  for (int i = 0; i < 8; ++i) {
    s += "v " + std::to_string(i & 1 ? sx : 0) + " " + std::to_string(i & 2 ? sy : 0) + " " +
         std::to_string(i & 4 ? sz : 0);
    if (colours) s += i < 4 ? " 1.0 0.0 0.0" : " 0.0 0.0 1.0";
    s += "\n";
  }
  // faces (1-based), outward counter-clockwise
  s += "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
  return s;
}

TEST_F(MeshImport, ObjWithVertexColoursAndScale) {
  const fs::path f = write("cube.obj", obj_box(2, 2, 2, true));
  MeshImportOptions opt;
  opt.scale = {0.05, 0.05, 0.05};
  auto m = load_mesh(f, opt);
  ASSERT_TRUE(m.ok()) << m.error().to_string();
  EXPECT_EQ(m->triangle_count(), 12u);
  const Box3 b = bounds(*m);
  EXPECT_NEAR(b.size().x(), 0.1, 1e-6);
  EXPECT_NEAR(b.size().z(), 0.1, 1e-6);
  ASSERT_EQ(m->colors.size(), m->positions.size());
  // bottom vertices red, top blue
  for (std::size_t v = 0; v < m->vertex_count(); ++v) {
    const bool top = m->positions[3 * v + 2] > 0.05f;
    EXPECT_EQ(m->colors[3 * v], top ? 0 : 255);
    EXPECT_EQ(m->colors[3 * v + 2], top ? 255 : 0);
  }
  EXPECT_EQ(m->normals.size(), m->positions.size());
  EXPECT_FALSE(m->texture);
}

TEST_F(MeshImport, PlyWithVertexColours) {
  std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float "
      "z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 4\n"
      "property list uchar int vertex_indices\nend_header\n"
      "0 0 0 10 200 30\n1 0 0 10 200 30\n0 1 0 10 200 30\n0 0 1 10 200 30\n"
      "3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  auto m = load_mesh(write("tet.ply", ply), MeshImportOptions{});
  ASSERT_TRUE(m.ok()) << m.error().to_string();
  EXPECT_EQ(m->triangle_count(), 4u);
  ASSERT_FALSE(m->colors.empty());
  EXPECT_EQ(m->colors[0], 10);
  EXPECT_EQ(m->colors[1], 200);
  EXPECT_EQ(m->colors[2], 30);
}

TEST_F(MeshImport, StlTakesTheGivenColour) {
  std::string stl = "solid t\n";
  auto facet = [&](const char* a, const char* b, const char* c) {
    stl += std::string("facet normal 0 0 0\nouter loop\nvertex ") + a + "\nvertex " + b +
           "\nvertex " + c + "\nendloop\nendfacet\n";
  };
  facet("0 0 0", "0 1 0", "1 0 0");
  facet("0 0 0", "1 0 0", "0 0 1");
  facet("0 0 0", "0 0 1", "0 1 0");
  facet("1 0 0", "0 1 0", "0 0 1");
  stl += "endsolid t\n";
  MeshImportOptions opt;
  opt.color = std::array<std::uint8_t, 3>{12, 34, 56};
  auto m = load_mesh(write("tet.stl", stl), opt);
  ASSERT_TRUE(m.ok()) << m.error().to_string();
  EXPECT_EQ(m->triangle_count(), 4u);
  EXPECT_EQ(m->colors[0], 12);
  EXPECT_EQ(m->colors[1], 34);
  EXPECT_EQ(m->colors[2], 56);
}

TEST_F(MeshImport, ColladaWithMaterialColour) {
  const std::string dae = R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="centimeter" meter="0.01"/><up_axis>Z_UP</up_axis></asset>
  <library_effects><effect id="red-fx"><profile_COMMON><technique sid="common"><lambert>
    <diffuse><color>0.8 0.1 0.1 1</color></diffuse></lambert></technique></profile_COMMON></effect></library_effects>
  <library_materials><material id="red" name="red"><instance_effect url="#red-fx"/></material></library_materials>
  <library_geometries><geometry id="tri" name="tri"><mesh>
    <source id="pos"><float_array id="pos-a" count="12">0 0 0 10 0 0 0 10 0 0 0 10</float_array>
      <technique_common><accessor source="#pos-a" count="4" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="verts"><input semantic="POSITION" source="#pos"/></vertices>
    <triangles material="mat" count="4"><input semantic="VERTEX" source="#verts" offset="0"/>
      <p>0 2 1 0 1 3 0 3 2 1 2 3</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="scene"><node id="n" name="n">
    <instance_geometry url="#tri"><bind_material><technique_common>
      <instance_material symbol="mat" target="#red"/></technique_common></bind_material></instance_geometry>
  </node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
)";
  auto m = load_mesh(write("tet.dae", dae), MeshImportOptions{});
  ASSERT_TRUE(m.ok()) << m.error().to_string();
  EXPECT_EQ(m->triangle_count(), 4u);
  const Box3 b = bounds(*m);
  // 10 units of 1 cm; Z_UP kept as is (z stays up)
  EXPECT_NEAR(b.size().z(), 0.1, 1e-5);
  EXPECT_NEAR(b.size().x(), 0.1, 1e-5);
  EXPECT_NEAR(m->colors[0], 204, 1);
  EXPECT_NEAR(m->colors[1], 26, 1);
}

void write_png(const fs::path& f, int w, int h, const std::vector<std::uint8_t>& rgb) {
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  img.width = w;
  img.height = h;
  img.format = PNG_FORMAT_RGB;
  ASSERT_TRUE(png_image_write_to_file(&img, f.c_str(), 0, rgb.data(), 0, nullptr));
}

std::vector<std::uint8_t> two_colour_texture(int w, int h) {
  // top half orange, bottom half teal
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      std::uint8_t* p = &rgb[(static_cast<std::size_t>(y) * w + x) * 3];
      if (y < h / 2) {
        p[0] = 250;
        p[1] = 140;
        p[2] = 20;
      } else {
        p[0] = 20;
        p[1] = 160;
        p[2] = 160;
      }
    }
  return rgb;
}

const char* kQuadObj =
    "mtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    "usemtl tex\nf 1/1 2/2 3/3 4/4\n";

TEST_F(MeshImport, TexturedQuadWithPngTexture) {
  write_png(dir_ / "tex.png", 16, 8, two_colour_texture(16, 8));
  write("quad.mtl", "newmtl tex\nKd 0.8 0.8 0.8\nmap_Kd tex.png\n");
  auto m = load_mesh(write("quad.obj", kQuadObj), MeshImportOptions{});
  ASSERT_TRUE(m.ok()) << m.error().to_string();
  ASSERT_TRUE(m->texture);
  EXPECT_EQ(m->texture->width, 16);
  EXPECT_EQ(m->texture->height, 8);
  EXPECT_EQ(m->texture->rgb[0], 250);                 // top row orange
  EXPECT_EQ(m->texture->rgb[(7 * 16) * 3 + 1], 160);  // bottom row teal
  ASSERT_EQ(m->texcoords.size(), 2 * m->vertex_count());
  EXPECT_EQ(m->colors[0], 255);  // textured: colour does not darken the texture
}

TEST_F(MeshImport, TexturedQuadWithJpegTexture) {
  const auto rgb = two_colour_texture(32, 32);
  JpegEncoder enc;
  auto jpg = enc.encode_rgb(rgb.data(), 32, 32, 95);
  ASSERT_TRUE(jpg.ok());
  std::ofstream(dir_ / "tex.jpg", std::ios::binary)
      .write(reinterpret_cast<const char*>(jpg->data()), static_cast<std::streamsize>(jpg->size()));
  write("quad.mtl", "newmtl tex\nKd 1 1 1\nmap_Kd tex.jpg\n");
  auto m = load_mesh(write("quad.obj", kQuadObj), MeshImportOptions{});
  ASSERT_TRUE(m.ok()) << m.error().to_string();
  ASSERT_TRUE(m->texture);
  EXPECT_EQ(m->texture->width, 32);
  EXPECT_NEAR(m->texture->rgb[0], 250, 8);
}

TEST_F(MeshImport, ImportedTextureRendersTheRightWayUp) {
  write_png(dir_ / "tex.png", 16, 8, two_colour_texture(16, 8));
  write("quad.mtl", "newmtl tex\nKd 1 1 1\nmap_Kd tex.png\n");
  auto m = load_mesh(write("quad.obj", kQuadObj), MeshImportOptions{});
  ASSERT_TRUE(m.ok()) << m.error().to_string();
  auto r = Renderer::create(320, 240);
  ASSERT_TRUE(r.ok());
  const int id = (*r)->add_mesh(*m);
  ASSERT_GE(id, 0);
  // looking down at the unit quad (z = 0) with image up = +y: the texture's
  // top row (v = 1, at y = 1) must be at the top of the image
  RenderRequest req;
  req.intrinsics = CameraIntrinsics::from_fov(320, 240, 1.0, 0.8, 0.1, 10);
  req.world_from_camera = look_at({0.5, 0.5, 1.0}, {0.5, 0.5, 0.0}, {0, 1, 0});
  req.lighting.ambient = 1;
  req.lighting.diffuse = 0;
  const DrawItem item{id, Eigen::Isometry3d::Identity(), 1};
  RenderedView view;
  ASSERT_TRUE((*r)->render(req, {&item, 1}, view).ok());
  auto at = [&](double x, double y) {
    auto p = project_world(req.intrinsics, req.world_from_camera, {x, y, 0});
    return &view.rgb[(static_cast<std::size_t>(std::lround(p->y())) * 320 + std::lround(p->x())) *
                     3];
  };
  const std::uint8_t* top = at(0.5, 0.8);
  const std::uint8_t* bottom = at(0.5, 0.2);
  EXPECT_NEAR(top[0], 250, 3);
  EXPECT_NEAR(top[1], 140, 3);
  EXPECT_NEAR(bottom[0], 20, 3);
  EXPECT_NEAR(bottom[2], 160, 3);
}

TEST_F(MeshImport, OversizeTextureIsOutOfRange) {
  write_png(dir_ / "tex.png", kMaxTextureSide + 1, 1,
            std::vector<std::uint8_t>(static_cast<std::size_t>(kMaxTextureSide + 1) * 3, 128));
  write("quad.mtl", "newmtl tex\nKd 1 1 1\nmap_Kd tex.png\n");
  auto m = load_mesh(write("quad.obj", kQuadObj), MeshImportOptions{});
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().code, "out_of_range");
  EXPECT_NE(m.error().message.find("tex.png"), std::string::npos);
}

TEST_F(MeshImport, MissingTextureIsAnErrorNamingIt) {
  write("quad.mtl", "newmtl tex\nKd 1 1 1\nmap_Kd nothere.png\n");
  auto m = load_mesh(write("quad.obj", kQuadObj), MeshImportOptions{});
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().code, "not_found");
  EXPECT_NE(m.error().message.find("nothere.png"), std::string::npos);
}

TEST_F(MeshImport, DescriptionAppliesScaleRotationMassAndRecentres) {
  write("block.obj", obj_box(4, 2, 1, false));  // 4 x 2 x 1 units
  write("block.json", R"({"name": "block", "label": "wooden block", "visual": "block.obj",
      "scale": 0.05, "rotation_rpy": [0, 0, 1.5707963267948966], "mass": 0.3, "friction": 0.5,
      "color": [200, 150, 100], "properties": ["slippery"]})");
  auto spec = load_object_description(dir_ / "block.json");
  ASSERT_TRUE(spec.ok()) << spec.error().to_string();
  EXPECT_EQ(spec->name, "block");
  EXPECT_EQ(spec->label, "wooden block");
  ASSERT_EQ(spec->parts.size(), 1u);
  const PartSpec& part = spec->parts[0];
  EXPECT_DOUBLE_EQ(part.mass, 0.3);
  EXPECT_EQ(spec->properties, std::vector<std::string>{"slippery"});
  const Box3 b = bounds(part.visual);
  // yaw 90 degrees: the 0.2 m side now runs along y
  EXPECT_NEAR(b.size().x(), 0.1, 1e-5);
  EXPECT_NEAR(b.size().y(), 0.2, 1e-5);
  EXPECT_NEAR(b.size().z(), 0.05, 1e-5);
  // origin at the bottom centre of the bounding box
  EXPECT_NEAR(b.lo.z(), 0.0, 1e-6);
  EXPECT_NEAR(b.lo.x() + b.hi.x(), 0.0, 1e-6);
  EXPECT_NEAR(b.lo.y() + b.hi.y(), 0.0, 1e-6);
  EXPECT_EQ(part.visual.colors[0], 200);
  // collision: a hull of the visual with the box's 8 corners
  ASSERT_EQ(part.shapes.size(), 1u);
  EXPECT_EQ(part.shapes[0].kind, ShapeKind::kConvexHull);
  EXPECT_DOUBLE_EQ(part.shapes[0].friction, 0.5);
  EXPECT_EQ(part.shapes[0].hull_points.size(), 8u);
  for (const Vec3& p : part.shapes[0].hull_points) {
    EXPECT_NEAR(std::abs(p.x), 0.05, 1e-5);
    EXPECT_NEAR(std::abs(p.y), 0.1, 1e-5);
    EXPECT_TRUE(std::abs(p.z) < 1e-5 || std::abs(p.z - 0.05) < 1e-5);
  }
}

TEST_F(MeshImport, DescriptionUpAxisYStandsTheObjectUpAndUsesTheCollisionFile) {
  write("tall.obj", obj_box(1, 3, 1, false));  // tall along file y
  // two collision pieces, one OBJ object each
  write("tall_col.obj",
        "o a\nv 0 0 0\nv 1 0 0\nv 0 1.5 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
        "o b\nv 0 1.5 0\nv 1 1.5 0\nv 0 3 0\nv 0 1.5 1\nf 5 7 6\nf 5 6 8\nf 5 8 7\nf 6 7 8\n");
  write("tall.json", R"({"name": "tall", "visual": "tall.obj", "collision": "tall_col.obj",
      "up_axis": "y", "scale": [0.1, 0.1, 0.1], "mass": 1.0, "com_offset": [0, 0, 0.05]})");
  auto spec = load_object_description(dir_ / "tall.json");
  ASSERT_TRUE(spec.ok()) << spec.error().to_string();
  const Box3 b = bounds(spec->parts[0].visual);
  EXPECT_NEAR(b.size().z(), 0.3, 1e-5);
  EXPECT_NEAR(b.lo.z(), 0.0, 1e-6);
  EXPECT_EQ(spec->label, "tall");  // defaults to the name
  ASSERT_EQ(spec->parts[0].shapes.size(), 2u);
  for (const auto& s : spec->parts[0].shapes) {
    EXPECT_EQ(s.hull_points.size(), 4u);
    for (const Vec3& p : s.hull_points) {
      EXPECT_GE(p.z, -1e-6);
      EXPECT_LE(p.z, 0.3 + 1e-6);
    }
  }
  EXPECT_TRUE(spec->has_com_override);
  EXPECT_DOUBLE_EQ(spec->com.z, 0.05);
}

TEST_F(MeshImport, MissingCorruptEmptyFilesAreErrorsNotCrashes) {
  auto missing = load_mesh(dir_ / "nope.obj", MeshImportOptions{});
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, "not_found");
  EXPECT_NE(missing.error().message.find("nope.obj"), std::string::npos);

  auto empty = load_mesh(write("empty.obj", ""), MeshImportOptions{});
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.error().code, "corrupt");

  std::mt19937 rng(3);
  for (const char* ext : {".obj", ".stl", ".ply", ".dae"}) {
    std::string junk(4096, '\0');
    for (char& c : junk) c = static_cast<char>(rng());
    auto r = load_mesh(write(std::string("junk") + ext, junk), MeshImportOptions{});
    ASSERT_FALSE(r.ok()) << ext;
    EXPECT_EQ(r.error().code, "corrupt") << ext << ": " << r.error().to_string();
  }
  // a truncated PLY
  auto trunc = load_mesh(write("t.ply",
                               "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n"
                               "property float y\nproperty float z\nelement face 4\n"
                               "property list uchar int vertex_indices\nend_header\n0 0 0\n"),
                         MeshImportOptions{});
  EXPECT_FALSE(trunc.ok());
  // a face index out of range
  auto bad_index =
      load_mesh(write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"), MeshImportOptions{});
  EXPECT_FALSE(bad_index.ok());

  MeshImportOptions neg;
  neg.scale = {1, -1, 1};
  EXPECT_EQ(load_mesh(write("c.obj", obj_box(1, 1, 1, false)), neg).error().field, "scale");
}

TEST_F(MeshImport, BadDescriptionsNameTheFileAndField) {
  write("c.obj", obj_box(1, 1, 1, false));
  auto field_of = [&](const std::string& json) {
    write("d.json", json);
    auto r = load_object_description(dir_ / "d.json");
    EXPECT_FALSE(r.ok()) << json;
    if (r.ok()) return std::string("<ok>");
    EXPECT_NE(r.error().message.find("d.json"), std::string::npos) << r.error().message;
    return r.error().field;
  };
  EXPECT_EQ(field_of("{not json"), "json");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":1,"colour":[1,2,3]})"), "colour");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":0})"), "mass");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":-2})"), "mass");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj"})"), "mass");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":1,"scale":0})"), "scale");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":1,"scale":[1,1]})"), "scale");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":"heavy"})"), "mass");
  EXPECT_EQ(field_of(R"({"visual":"c.obj","mass":1})"), "name");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"none.obj","mass":1})"), "visual");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","collision":"none.obj","mass":1})"),
            "collision");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":1,"up_axis":"x"})"), "up_axis");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":1,"color":[1,2,300]})"), "color[2]");
  EXPECT_EQ(field_of(R"({"name":"c","visual":"c.obj","mass":1,"properties":["magic"]})"),
            "properties");
  EXPECT_EQ(load_object_description(dir_ / "missing.json").error().code, "not_found");
}

TEST(HullReduction, KeepsAtMostTheLimitAndOnlyHullPoints) {
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 1);
  std::vector<Vec3> pts;
  for (int i = 0; i < 5000; ++i) {
    Eigen::Vector3d p(g(rng), g(rng), g(rng));
    p = p.normalized() * 0.05;  // on a sphere of 5 cm
    if (i % 2) p *= 0.5;        // and inside it
    pts.push_back({p.x(), p.y(), p.z()});
  }
  const auto hull = reduce_hull_points(pts, 100);
  EXPECT_LE(hull.size(), 100u);
  EXPECT_GT(hull.size(), 60u);
  for (const Vec3& p : hull) EXPECT_NEAR(std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z), 0.05, 1e-9);
  EXPECT_TRUE(reduce_hull_points({}, 100).empty());
}

// Real scanned objects (../shared/assets), sizes from ASSETS.md.
fs::path assets() {
  return fs::path(GRASPLAB_SOURCE_DIR) / ".." / "shared" / "assets" / "objects";
}

class SharedAssets : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(assets())) GTEST_SKIP() << "no ../shared/assets";
    dir_ = fs::temp_directory_path() / ("grasplab_assets_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  // a description beside the asset cannot be written (read-only), so paths
  // in it point back into the asset folder
  Result<ObjectSpec> load(const std::string& json) {
    std::ofstream(dir_ / "o.json") << json;
    return load_object_description(dir_ / "o.json");
  }
  std::string rel(const std::string& p) { return fs::relative(assets() / p, dir_).string(); }
  fs::path dir_;
};

TEST_F(SharedAssets, DuckStandsUpWithItsTextureAndRealSize) {
  auto s =
      load(R"({"name":"duck","visual":")" + rel("bullet_duck/duck.obj") + R"(","collision":")" +
           rel("bullet_duck/duck_vhacd.obj") + R"(","scale":0.05,"up_axis":"y","mass":0.1})");
  ASSERT_TRUE(s.ok()) << s.error().to_string();
  const Mesh& m = s->parts[0].visual;
  ASSERT_TRUE(m.texture);
  EXPECT_EQ(m.texture->width, 512);
  const Box3 b = bounds(m);
  // ASSETS.md: 0.082 x 0.077 x 0.057 in file axes (y up) -> z extent 0.077
  EXPECT_NEAR(b.size().x(), 0.082, 0.003);
  EXPECT_NEAR(b.size().z(), 0.077, 0.003);
  EXPECT_NEAR(b.size().y(), 0.057, 0.003);
  EXPECT_GE(s->parts[0].shapes.size(), 1u);
  for (const auto& sh : s->parts[0].shapes) EXPECT_LE(sh.hull_points.size(), kMaxHullPoints);

  // rendered from the front, the duck is yellow (its texture), not grey
  auto r = Renderer::create(320, 240);
  ASSERT_TRUE(r.ok());
  const int id = (*r)->add_mesh(m);
  ASSERT_GE(id, 0);
  RenderRequest req;
  req.intrinsics = CameraIntrinsics::from_fov(320, 240, 0.5, 0.38, 0.05, 5);
  req.world_from_camera = look_at({0.4, 0, 0.04}, {0, 0, 0.035});
  req.want_labels = true;
  const DrawItem item{id, Eigen::Isometry3d::Identity(), 3};
  RenderedView view;
  ASSERT_TRUE((*r)->render(req, {&item, 1}, view).ok());
  double rs = 0, gs = 0, bs = 0;
  int n = 0;
  for (std::size_t i = 0; i < view.labels.size(); ++i)
    if (view.labels[i] == 3) {
      rs += view.rgb[3 * i];
      gs += view.rgb[3 * i + 1];
      bs += view.rgb[3 * i + 2];
      ++n;
    }
  ASSERT_GT(n, 2000);
  EXPECT_GT(rs / n, 1.5 * bs / n);
  EXPECT_GT(gs / n, 1.2 * bs / n);
}

TEST_F(SharedAssets, MugAndOrangeHaveTheirRealSizes) {
  auto mug = load(R"({"name":"mug","visual":")" + rel("bullet_mug/mug.obj") + R"(","collision":")" +
                  rel("bullet_mug/mug_col.obj") + R"(","mass":0.3,"color":[230,230,240]})");
  ASSERT_TRUE(mug.ok()) << mug.error().to_string();
  Box3 b = bounds(mug->parts[0].visual);
  EXPECT_NEAR(b.size().x(), 0.082, 0.003);
  EXPECT_NEAR(b.size().y(), 0.122, 0.003);
  EXPECT_NEAR(b.size().z(), 0.100, 0.003);
  auto orange = load(R"({"name":"orange","visual":")" + rel("ycb_orange/textured.obj") +
                     R"(","collision":")" + rel("ycb_orange/collision.obj") + R"(","mass":0.14})");
  ASSERT_TRUE(orange.ok()) << orange.error().to_string();
  ASSERT_TRUE(orange->parts[0].visual.texture);
  b = bounds(orange->parts[0].visual);
  EXPECT_NEAR(b.size().x(), 0.072, 0.003);
  EXPECT_NEAR(b.size().y(), 0.074, 0.003);
  EXPECT_NEAR(b.size().z(), 0.071, 0.003);
}

TEST_F(SharedAssets, GazeboBowlColladaIsUpright) {
  auto bowl = load(R"({"name":"bowl","visual":")" + rel("gazebo_bowl/meshes/bowl.dae") +
                   R"(","mass":0.1})");
  ASSERT_TRUE(bowl.ok()) << bowl.error().to_string();
  const Box3 b = bounds(bowl->parts[0].visual);
  // model.sdf: a cylinder of radius 0.098 and height 0.035 -> wide and flat
  EXPECT_NEAR(b.size().x(), 0.196, 0.02);
  EXPECT_NEAR(b.size().y(), 0.196, 0.02);
  EXPECT_LT(b.size().z(), 0.08);
}

}  // namespace
}  // namespace grasplab::sim
