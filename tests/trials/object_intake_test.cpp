// The object library's intake on a textured mesh the test writes (OBJ + MTL
// + PNG + description): properties, turntable previews rendered by the
// simulator, importer errors naming the uploaded file and field, and the
// `grasplab objects` command line on a real SQLite database.
#include "grasplab/trials/object_intake.hpp"
#include "cli_run.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <gtest/gtest.h>
#include <png.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../support/object_files.hpp"
#include "cli_objects.hpp"
#include "grasplab/storage/object_archive.hpp"
#include "test_db.hpp"

namespace grasplab::trials {
namespace {

using grasplab::testing::bytes_of;
using grasplab::testing::texture_png;
using grasplab::testing::textured_box;
using grasplab::testing::zip_of;

namespace fs = std::filesystem;

// Decodes a PNG; counts pixels far from the renderer's grey background and
// the red / blue texture pixels among them.
struct PngStats {
  int width = 0, height = 0, object = 0, red = 0, blue = 0;
};
PngStats png_stats(const std::vector<std::uint8_t>& png) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  PngStats s;
  if (!png_image_begin_read_from_memory(&img, png.data(), png.size())) return s;
  img.format = PNG_FORMAT_RGB;
  std::vector<std::uint8_t> rgb(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, rgb.data(), 0, nullptr)) return s;
  s.width = static_cast<int>(img.width);
  s.height = static_cast<int>(img.height);
  for (std::size_t i = 0; i + 2 < rgb.size(); i += 3) {
    const int r = rgb[i], g = rgb[i + 1], b = rgb[i + 2];
    if (std::abs(r - 200) + std::abs(g - 200) + std::abs(b - 200) > 60) ++s.object;
    if (r > 2 * b && r > 2 * g) ++s.red;
    if (b > 2 * r && b > 2 * g) ++s.blue;
  }
  return s;
}

TEST(ObjectIntake, ATexturedMeshGetsItsPropertiesAndATurntableOfPreviews) {
  auto files = storage::read_object_archive(zip_of(textured_box("crate", 0.06, 0.04, 0.1)));
  ASSERT_TRUE(files.ok()) << files.error().to_string();
  auto in = intake_object(*files);
  ASSERT_TRUE(in.ok()) << in.error().to_string();
  const storage::NewLibraryObject& o = in->object;
  EXPECT_EQ(o.name, "crate");
  EXPECT_EQ(o.description_file, "crate.json");
  EXPECT_NEAR(o.extent_m.x, 0.06, 1e-4);
  EXPECT_NEAR(o.extent_m.y, 0.04, 1e-4);
  EXPECT_NEAR(o.extent_m.z, 0.10, 1e-4);
  EXPECT_DOUBLE_EQ(o.mass_kg, 0.25);
  EXPECT_GE(o.hull_count, 1);
  EXPECT_EQ(o.files.size(), 4u);
  EXPECT_TRUE(in->problems.empty()) << in->problems.front();
  ASSERT_EQ(o.previews.size(), 4u);
  int red = 0, blue = 0;
  for (const auto& p : o.previews) {
    const PngStats s = png_stats(p);
    EXPECT_EQ(s.width, 256);
    EXPECT_EQ(s.height, 256);
    // The object fills a good part of each view (not an empty frame).
    EXPECT_GT(s.object, 256 * 256 / 20);
    red += s.red;
    blue += s.blue;
  }
  // The texture is on it: both of its colours are seen.
  EXPECT_GT(red, 500);
  EXPECT_GT(blue, 500);

  // And it loads back from the stored files as the simulator's object.
  auto spec = load_library_object(o.files, o.description_file);
  ASSERT_TRUE(spec.ok()) << spec.error().to_string();
  EXPECT_EQ(spec->name, "crate");
  ASSERT_FALSE(spec->parts.empty());
  EXPECT_NE(spec->parts[0].visual.texture, nullptr);
}

TEST(ObjectIntake, ImporterErrorsNameTheUploadedFileAndFieldNotATemporaryPath) {
  auto files = textured_box("crate", 0.06, 0.04, 0.1, R"(, "friction": 9)");
  auto r = intake_object(files);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "invalid_argument");
  EXPECT_EQ(r.error().field, "friction");
  EXPECT_NE(r.error().message.find("crate.json"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().message.find("grasplab_object_"), std::string::npos) << r.error().message;

  files = textured_box("crate", 0.06, 0.04, 0.1);
  files.erase(files.begin() + 1);  // the OBJ is missing
  r = intake_object(files);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "visual") << r.error().to_string();
  EXPECT_NE(r.error().message.find("mesh/box.obj"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().message.find("grasplab_object_"), std::string::npos) << r.error().message;

  files = textured_box("crate", 0.06, 0.04, 0.1);
  files.erase(files.begin());  // no description
  r = intake_object(files);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "archive");
  EXPECT_NE(r.error().message.find("no object description"), std::string::npos);

  files = textured_box("crate", 0.06, 0.04, 0.1);
  files.push_back({"other.json", bytes_of("{}")});
  r = intake_object(files);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("several .json"), std::string::npos);

  // Multipart-style file lists get the same path rules as archives.
  files = textured_box("crate", 0.06, 0.04, 0.1);
  files.push_back({"../../escape.png", {1, 2}});
  r = intake_object(files);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, "invalid_argument");
  EXPECT_FALSE(fs::exists(fs::temp_directory_path() / "escape.png"));

  files = textured_box("Crate Box", 0.06, 0.04, 0.1);
  r = intake_object(files);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().field, "name");
}

TEST(ObjectIntake, ObjectsTooBigForTheTableOrTheGripperAreReportedWithTheReason) {
  auto in = intake_object(textured_box("plank", 0.5, 0.45, 0.03));
  ASSERT_TRUE(in.ok()) << in.error().to_string();
  ASSERT_FALSE(in->problems.empty());
  EXPECT_NE(in->problems.front().find("too big for the table"), std::string::npos)
      << in->problems.front();
  auto book = intake_object(textured_box("book", 0.24, 0.12, 0.04));
  ASSERT_TRUE(book.ok()) << book.error().to_string();
  ASSERT_EQ(book->problems.size(), 1u);
  EXPECT_NE(book->problems[0].find("gripper cannot hold"), std::string::npos) << book->problems[0];
}

using grasplab::testing::CliRun;

CliRun objects(std::vector<std::string> args) {
  return grasplab::testing::run_cli("objects", std::move(args), cli::run_objects_command);
}

TEST(CliObjects, AddListShowRemoveOnARealDatabase) {
  testing::TempDb db;
  db.store.reset();  // the command opens its own
  const fs::path zip = db.dir / "crate.zip";
  {
    const auto bytes = zip_of(textured_box("crate", 0.06, 0.04, 0.1));
    std::ofstream(zip, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()),
               static_cast<std::streamsize>(bytes.size()));
  }
  CliRun r = objects({"add", "--db", db.path, zip.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("added crate@1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("6.0 x 4.0 x 10.0 cm"), std::string::npos) << r.out;

  // A folder of the same object is version 2.
  const fs::path folder = db.dir / "crate";
  grasplab::testing::write_files(folder, textured_box("crate", 0.06, 0.04, 0.12));
  r = objects({"add", "--db", db.path, folder.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("added crate@2"), std::string::npos) << r.out;

  r = objects({"list", "--db", db.path, "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  auto list = nlohmann::json::parse(r.out);
  ASSERT_EQ(list.size(), 2u);
  EXPECT_NEAR(list[1]["extent_m"][2].get<double>(), 0.12, 1e-4);

  const fs::path out = db.dir / "previews";
  r = objects({"show", "--db", db.path, "crate@1", "--previews", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("mesh/tex.png"), std::string::npos) << r.out;
  ASSERT_TRUE(fs::exists(out / "crate_1_3.png"));
  std::ifstream f(out / "crate_1_0.png", std::ios::binary);
  std::vector<std::uint8_t> png((std::istreambuf_iterator<char>(f)), {});
  EXPECT_GT(png_stats(png).object, 1000);

  r = objects({"remove", "--db", db.path, "crate"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("crate@N"), std::string::npos) << r.err;
  r = objects({"remove", "--db", db.path, "crate@1"});
  ASSERT_EQ(r.code, 0) << r.err;
  r = objects({"show", "--db", db.path, "crate@1"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("not_found"), std::string::npos) << r.err;
  r = objects({"show", "--db", db.path, "crate"});  // the newest left
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("crate@2"), std::string::npos);

  // A hostile archive is a clear error and nothing is stored.
  const fs::path evil = db.dir / "evil.zip";
  {
    auto files = textured_box("crate", 0.06, 0.04, 0.1);
    files.push_back({"../../evil.png", {1}});
    // zip_of puts everything under upload/: upload/../../evil.png escapes.
    const auto bytes = zip_of(files);
    std::ofstream(evil, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()),
               static_cast<std::streamsize>(bytes.size()));
  }
  r = objects({"add", "--db", db.path, evil.string()});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("could escape"), std::string::npos) << r.err;
  r = objects({"list", "--db", db.path, "--json"});
  EXPECT_EQ(nlohmann::json::parse(r.out).size(), 1u);

  EXPECT_EQ(objects({"add", "--db", db.path}).code, 2);
  EXPECT_EQ(objects({"frob", "--db", db.path}).code, 2);
  EXPECT_EQ(objects({"list"}).code, 2);
}

TEST(CliObjects, SetsOfCatalogAndLibraryObjectsThatEnvironmentsCanName) {
  testing::TempDb db;
  db.store.reset();
  const fs::path folder = db.dir / "crate";
  grasplab::testing::write_files(folder, textured_box("crate", 0.05, 0.05, 0.09));
  ASSERT_EQ(objects({"add", "--db", db.path, folder.string()}).code, 0);
  CliRun r = objects({"set-add", "--db", db.path, "kitchen", "ball", "crate", "bowl"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("kitchen (id 1): ball crate bowl"), std::string::npos) << r.out;
  r = objects({"sets", "--db", db.path, "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  auto sets = nlohmann::json::parse(r.out);
  ASSERT_EQ(sets.size(), 1u);
  EXPECT_EQ(sets[0]["members"][1]["object_name"], "crate");
  EXPECT_EQ(sets[0]["members"][1]["object_version"], 1);
  EXPECT_EQ(sets[0]["objects"], nlohmann::json({"ball", "crate", "bowl"}));
  // the library set resolves for a scene: the crate loads from its stored files
  {
    auto s = storage::open_store("sqlite:" + db.path);
    ASSERT_TRUE(s.ok());
    auto resolved = resolve_object_set(**s, "kitchen");
    ASSERT_TRUE(resolved.ok()) << resolved.error().to_string();
    ASSERT_EQ(resolved->objects.size(), 3u);
    EXPECT_EQ(resolved->objects[1].name, "crate");
    EXPECT_NEAR(visual_extent(resolved->objects[1]).z, 0.09, 1e-4);
    EXPECT_TRUE(resolved->problems.empty());
    // built-in forms keep working, and unknown names are named
    EXPECT_EQ(resolve_object_set(**s, "default")->objects.size(), 10u);
    EXPECT_EQ(resolve_object_set(**s, "ball,cup")->objects.size(), 2u);
    auto unknown = resolve_object_set(**s, "ball,teapot");
    ASSERT_FALSE(unknown.ok());
    EXPECT_EQ(unknown.error().field, "object_set");
    EXPECT_NE(unknown.error().message.find("'teapot'"), std::string::npos);
  }
  // refused: names a built-in form could be read as, unknown members, two
  // objects of one scene name, a duplicate set name
  r = objects({"set-add", "--db", db.path, "default", "ball"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("built-in"), std::string::npos) << r.err;
  r = objects({"set-add", "--db", db.path, "a,b", "ball"});
  EXPECT_EQ(r.code, 1);
  r = objects({"set-add", "--db", db.path, "other", "ball", "teapot"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("'teapot' is neither"), std::string::npos) << r.err;
  r = objects({"set-add", "--db", db.path, "twice", "ball", "ball"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("two objects named 'ball'"), std::string::npos) << r.err;
  r = objects({"set-add", "--db", db.path, "kitchen", "cup"});
  EXPECT_EQ(r.code, 1);
  r = objects({"sets", "--db", db.path, "--json"});
  EXPECT_EQ(nlohmann::json::parse(r.out).size(), 1u);  // nothing half-made stayed
  // the object cannot go while the set lists it; the set can go
  r = objects({"remove", "--db", db.path, "crate@1"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("kitchen"), std::string::npos) << r.err;
  ASSERT_EQ(objects({"set-remove", "--db", db.path, "kitchen"}).code, 0);
  EXPECT_EQ(objects({"remove", "--db", db.path, "crate@1"}).code, 0);
  EXPECT_EQ(objects({"set-add", "--db", db.path, "kitchen"}).code, 2);  // no members
}

}  // namespace
}  // namespace grasplab::trials
