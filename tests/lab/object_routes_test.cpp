// The object library routes on the real server with the live lab (its
// ObjectServices: the mesh importer and the OSMesa preview renderer), a real
// SQLite file and HTTP on loopback: uploads as .zip, .tar.gz and multipart
// folders, importer errors naming the uploaded file and field, hostile
// archives refused with nothing stored, the upload body limit, previews that
// decode as PNGs, versions, object sets and what deleting is refused by.
#include <gtest/gtest.h>
#include <png.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "../server/test_server.hpp"
#include "../support/object_files.hpp"
#include "grasplab/lab/lab_server.hpp"
#include "grasplab/server/app.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::lab {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using server::testing::ApiClient;
using server::testing::Reply;

struct File {
  std::string path;
  std::string bytes;
};

// A textured 6 x 4 x sz cm box object (tests/support/object_files.hpp).
std::vector<File> textured_box(const std::string& name, double sz = 0.1,
                               const std::string& extra = "") {
  std::vector<File> out;
  for (const storage::ObjectFile& f : grasplab::testing::textured_box(name, 0.06, 0.04, sz, extra))
    out.push_back({f.path, std::string(f.bytes.begin(), f.bytes.end())});
  return out;
}

enum class Format { zip, tar_gz };

// An archive in memory, every path under `prefix`; a file whose bytes start
// with "->" is a symbolic link to the rest.
std::string archive_of(const std::vector<File>& files, Format fmt,
                       const std::string& prefix = "upload/") {
  std::vector<storage::ObjectFile> of;
  for (const File& f : files) of.push_back({f.path, {f.bytes.begin(), f.bytes.end()}});
  const std::vector<std::uint8_t> a = grasplab::testing::archive_of(of, fmt == Format::zip, prefix);
  return {a.begin(), a.end()};
}

// A multipart/form-data body of files named by their relative path, as the
// page sends a folder (webkitRelativePath in the filename).
std::string multipart_of(const std::vector<File>& files, const std::string& boundary,
                         const std::string& folder = "crate/") {
  std::string b;
  for (const auto& f : files) {
    b += "--" + boundary + "\r\n";
    b += "Content-Disposition: form-data; name=\"files\"; filename=\"" + folder + f.path + "\"\r\n";
    b += "Content-Type: application/octet-stream\r\n\r\n";
    b += f.bytes;
    b += "\r\n";
  }
  b += "--" + boundary + "--\r\n";
  return b;
}

struct Png {
  bool ok = false;
  int width = 0, height = 0, object_pixels = 0;
};
// Decodes a PNG and counts the pixels far from the renderer's grey background.
Png decode_png(const std::string& bytes) {
  Png p;
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&img, bytes.data(), bytes.size())) return p;
  img.format = PNG_FORMAT_RGB;
  std::vector<std::uint8_t> rgb(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, rgb.data(), 0, nullptr)) return p;
  p.ok = true;
  p.width = static_cast<int>(img.width);
  p.height = static_cast<int>(img.height);
  for (std::size_t i = 0; i + 2 < rgb.size(); i += 3)
    if (std::abs(rgb[i] - 200) + std::abs(rgb[i + 1] - 200) + std::abs(rgb[i + 2] - 200) > 60)
      ++p.object_pixels;
  return p;
}

std::string temp_dir() {
  std::random_device rd;
  fs::path p = fs::temp_directory_path() /
               ("grasplab_objroutes_" + std::to_string(::getpid()) + "_" + std::to_string(rd()));
  fs::create_directories(p);
  return p.string();
}

class ObjectRoutes : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = temp_dir();
    db_path_ = dir_ + "/lab.db";
    for (const char* who : {"researcher", "participant"}) {
      auto id = server::create_user_in_db(db_path_, who, std::string(who) + "@example.org", who,
                                          "correct horse battery", server::KdfStrength::min);
      ASSERT_TRUE(id.ok()) << id.error().to_string();
    }
    LabServerOptions o;
    o.db_path = db_path_;
    o.clock = &clock_;
    o.sim_speed = 0;
    o.manual_stepping = true;
    auto s = LabServer::start(o);
    ASSERT_TRUE(s.ok()) << s.error().to_string();
    server_ = std::move(*s);
    researcher_ = std::make_unique<ApiClient>(server_->port());
    ASSERT_EQ(researcher_->login("researcher", "correct horse battery").status, 200);
  }
  void TearDown() override {
    server_.reset();
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  Reply upload(const std::string& body, const std::string& type, const std::string& query = "") {
    return researcher_->send("POST", "/api/objects" + query, body, {{"Content-Type", type}});
  }
  // The library as stored (a second connection to the database).
  std::size_t stored_objects() {
    auto s = storage::open_store(db_path_);
    EXPECT_TRUE(s.ok());
    auto list = (*s)->objects().list_objects();
    EXPECT_TRUE(list.ok());
    return list.ok() ? list->size() : 0;
  }
  std::string origin() const { return "http://127.0.0.1:" + std::to_string(server_->port()); }

  ManualClock clock_;
  std::string dir_, db_path_;
  std::unique_ptr<LabServer> server_;
  std::unique_ptr<ApiClient> researcher_;
};

TEST_F(ObjectRoutes, ZipTarGzAndMultipartUploadsAreStoredWithPropertiesAndPreviews) {
  // .zip
  Reply r = upload(archive_of(textured_box("crate"), Format::zip), "application/zip");
  ASSERT_EQ(r.status, 201) << r.body;
  json o = r.j()["object"];
  EXPECT_EQ(o["name"], "crate");
  EXPECT_EQ(o["version"], 1);
  EXPECT_EQ(o["description_file"], "crate.json");
  EXPECT_NEAR(o["extent_m"]["x"].get<double>(), 0.06, 1e-4);
  EXPECT_NEAR(o["extent_m"]["y"].get<double>(), 0.04, 1e-4);
  EXPECT_NEAR(o["extent_m"]["z"].get<double>(), 0.10, 1e-4);
  EXPECT_DOUBLE_EQ(o["mass_kg"].get<double>(), 0.25);
  EXPECT_GE(o["hull_count"].get<int>(), 1);
  EXPECT_EQ(o["file_count"], 4);
  EXPECT_GT(o["total_bytes"].get<int>(), 100);
  EXPECT_EQ(o["preview_count"], 4);
  EXPECT_TRUE(o["created_by"].is_number());
  EXPECT_EQ(o["created_at_ms"].get<std::int64_t>(), clock_.now_ms());
  ASSERT_TRUE(o["problems"].is_array());
  EXPECT_TRUE(o["problems"].empty()) << o["problems"].dump();
  const std::int64_t crate1 = o["id"];

  // .tar.gz of another object (gzip content type)
  r = upload(archive_of(textured_box("tin", 0.08), Format::tar_gz), "application/gzip");
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["object"]["name"], "tin");
  EXPECT_NEAR(r.j()["object"]["extent_m"]["z"].get<double>(), 0.08, 1e-4);

  // multipart folder upload of the same name: the next version
  const std::string boundary = "----grasplabBoundary7MA4YWxkTrZu0gW";
  r = upload(multipart_of(textured_box("crate", 0.12), boundary),
             "multipart/form-data; boundary=" + boundary);
  ASSERT_EQ(r.status, 201) << r.body;
  o = r.j()["object"];
  EXPECT_EQ(o["name"], "crate");
  EXPECT_EQ(o["version"], 2);
  EXPECT_EQ(o["description_file"], "crate.json");  // the folder "crate/" stripped
  EXPECT_NEAR(o["extent_m"]["z"].get<double>(), 0.12, 1e-4);
  const std::int64_t crate2 = o["id"];

  // the list: every version; v1 unchanged by v2
  r = researcher_->get("/api/objects");
  ASSERT_EQ(r.status, 200) << r.body;
  const json list = r.j()["objects"];
  ASSERT_EQ(list.size(), 3u);
  int crates = 0;
  for (const auto& x : list)
    if (x["name"] == "crate") {
      ++crates;
      if (x["id"] == crate1) {
        EXPECT_EQ(x["version"], 1);
        EXPECT_NEAR(x["extent_m"]["z"].get<double>(), 0.10, 1e-4);
      }
    }
  EXPECT_EQ(crates, 2);

  // show: files and preview URLs
  r = researcher_->get("/api/objects/" + std::to_string(crate1));
  ASSERT_EQ(r.status, 200) << r.body;
  o = r.j()["object"];
  ASSERT_EQ(o["files"].size(), 4u);
  bool has_obj = false;
  for (const auto& f : o["files"])
    if (f["path"] == "mesh/box.obj") has_obj = f["bytes"].get<std::size_t>() > 100;
  EXPECT_TRUE(has_obj) << o["files"].dump();
  EXPECT_EQ(o["description"]["name"], "crate");
  ASSERT_EQ(o["preview_urls"].size(), 4u);

  // every preview is a PNG of the object
  for (const auto& url : o["preview_urls"]) {
    r = researcher_->get(url.get<std::string>());
    ASSERT_EQ(r.status, 200) << url;
    EXPECT_EQ(r.header("content-type"), "image/png");
    ASSERT_GE(r.body.size(), 8u);
    EXPECT_EQ(r.body.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
    const Png p = decode_png(r.body);
    ASSERT_TRUE(p.ok);
    EXPECT_EQ(p.width, 256);
    EXPECT_EQ(p.height, 256);
    EXPECT_GT(p.object_pixels, 256 * 256 / 20);
  }
  EXPECT_EQ(researcher_->get("/api/objects/" + std::to_string(crate1) + "/previews/4").status, 404);
  EXPECT_EQ(researcher_->get("/api/objects/" + std::to_string(crate1) + "/previews/x").status, 404);
  EXPECT_EQ(researcher_->get("/api/objects/99999").status, 404);
  EXPECT_NE(crate1, crate2);
}

TEST_F(ObjectRoutes, ImporterErrorsNameTheUploadedFileAndField) {
  Reply r = upload(archive_of(textured_box("crate", 0.1, R"(, "friction": 9)"), Format::zip),
                   "application/zip");
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_code(), "invalid_argument");
  EXPECT_EQ(r.error_field(), "friction");
  const std::string msg = r.j()["error"]["message"];
  EXPECT_NE(msg.find("crate.json"), std::string::npos) << msg;
  EXPECT_EQ(msg.find("grasplab_object_"), std::string::npos) << msg;

  auto files = textured_box("crate");
  files.erase(files.begin() + 1);  // the OBJ is missing
  r = upload(archive_of(files, Format::tar_gz), "application/x-gzip");
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "visual");
  EXPECT_NE(r.body.find("mesh/box.obj"), std::string::npos) << r.body;

  // ?description= picks one of two descriptions; a missing one is named
  files = textured_box("crate");
  files.push_back({"other.json", "{}"});
  r = upload(archive_of(files, Format::zip), "application/zip");
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "archive");
  r = upload(archive_of(files, Format::zip), "application/zip", "?description=crate.json");
  EXPECT_EQ(r.status, 201) << r.body;
  r = upload(archive_of(files, Format::zip), "application/zip", "?description=nope.json");
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_NE(r.body.find("nope.json"), std::string::npos) << r.body;

  // not an archive at all
  r = upload("this is not a zip file, only text", "application/zip");
  EXPECT_EQ(r.status, 400) << r.body;
  // a JSON body is not an upload
  r = upload("{}", "application/json");
  EXPECT_EQ(r.status, 415) << r.body;
  EXPECT_EQ(stored_objects(), 1u);
}

TEST_F(ObjectRoutes, HostileArchivesAreRefusedAndNothingIsStored) {
  // a path that climbs out of its folder
  auto files = textured_box("crate");
  files.push_back({"../../evil.png", "x"});
  Reply r = upload(archive_of(files, Format::zip), "application/zip");
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "archive");
  EXPECT_NE(r.body.find("could escape"), std::string::npos) << r.body;
  EXPECT_FALSE(fs::exists(fs::temp_directory_path() / "evil.png"));

  // a symbolic link
  files = textured_box("crate");
  files.push_back({"mesh/link.png", "->/etc/passwd"});
  r = upload(archive_of(files, Format::tar_gz), "application/gzip");
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "archive");
  EXPECT_NE(r.body.find("symbolic link"), std::string::npos) << r.body;

  // a zip bomb: 70 MiB of zeros (a few hundred KiB compressed), more than
  // one file may decompress to
  files = textured_box("crate");
  files.push_back({"mesh/bomb.bin", std::string(70u << 20, '\0')});
  const std::string bomb = archive_of(files, Format::zip);
  ASSERT_LT(bomb.size(), 2u << 20);
  r = upload(bomb, "application/zip");
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "archive");
  EXPECT_NE(r.body.find("more than"), std::string::npos) << r.body;

  // a truncated archive
  const std::string good = archive_of(textured_box("crate"), Format::tar_gz);
  r = upload(good.substr(0, good.size() / 2), "application/gzip");
  EXPECT_EQ(r.status, 400) << r.body;

  // multipart: a climbing path, a duplicate, a truncated body, no boundary
  const std::string bd = "b0undary";
  files = textured_box("crate");
  files.push_back({"../evil.png", "x"});
  r = upload(multipart_of(files, bd, ""), "multipart/form-data; boundary=" + bd);
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "multipart");
  EXPECT_NE(r.body.find("../evil.png"), std::string::npos) << r.body;
  files = textured_box("crate");
  files.push_back(files[1]);
  r = upload(multipart_of(files, bd), "multipart/form-data; boundary=" + bd);
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_NE(r.body.find("twice"), std::string::npos) << r.body;
  const std::string mp = multipart_of(textured_box("crate"), bd);
  r = upload(mp.substr(0, mp.size() - 40), "multipart/form-data; boundary=" + bd);
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_NE(r.body.find("not closed"), std::string::npos) << r.body;
  r = upload(mp, "multipart/form-data");
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_NE(r.body.find("boundary"), std::string::npos) << r.body;
  // too many files
  files.clear();
  for (std::size_t i = 0; i <= storage::kMaxObjectFiles; ++i)
    files.push_back({"f" + std::to_string(i) + ".txt", "x"});
  r = upload(multipart_of(files, bd), "multipart/form-data; boundary=" + bd);
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_NE(r.body.find("more than"), std::string::npos) << r.body;

  EXPECT_EQ(stored_objects(), 0u);
  // the server still serves
  EXPECT_EQ(upload(good, "application/gzip").status, 201);
}

TEST_F(ObjectRoutes, LargeUploadsPassAndBodiesOverTheUploadLimitAre413) {
  // an archive of a few MiB (incompressible extra file): more than the
  // ordinary 1 MiB body limit, within the upload limit
  auto files = textured_box("crate");
  std::mt19937 rng(5);
  std::string noise(3u << 20, '\0');
  for (auto& c : noise) c = static_cast<char>(rng());
  files.push_back({"scan/raw.bin", noise});
  Reply r = upload(archive_of(files, Format::zip), "application/zip");
  ASSERT_EQ(r.status, 201) << r.body.substr(0, 300);
  EXPECT_EQ(r.j()["object"]["file_count"], 5);

  // a Content-Length over max_upload_bytes (80 MiB) is refused at the
  // header, before any of the body is sent (curl waits for 100 Continue)
  const std::string head =
      "POST /api/objects HTTP/1.1\r\nHost: 127.0.0.1\r\n"
      "Content-Type: application/zip\r\nExpect: 100-continue\r\n"
      "Content-Length: " +
      std::to_string((80u << 20) + 1) + "\r\n\r\n";
  bots::HttpClient raw("127.0.0.1", server_->port());
  auto reply = raw.raw(head);
  ASSERT_TRUE(reply.ok()) << reply.error().to_string();
  EXPECT_EQ(reply->rfind("HTTP/1.1 413", 0), 0u) << reply->substr(0, 200);
  // and the ordinary limit still holds on other routes
  auto other = raw.raw(
      "POST /api/studies HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
      "Content-Length: " +
      std::to_string((1u << 20) + 1) + "\r\n\r\n");
  ASSERT_TRUE(other.ok());
  EXPECT_EQ(other->rfind("HTTP/1.1 413", 0), 0u) << other->substr(0, 200);
  EXPECT_EQ(stored_objects(), 1u);
}

TEST_F(ObjectRoutes, SetsOfBuiltInAndLibraryObjectsAndWhatDeletingIsRefusedBy) {
  Reply r = upload(archive_of(textured_box("crate"), Format::zip), "application/zip");
  ASSERT_EQ(r.status, 201) << r.body;
  const std::int64_t crate = r.j()["object"]["id"];

  r = researcher_->get("/api/object-sets");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_TRUE(r.j()["sets"].empty());
  const json builtins = r.j()["builtin_objects"];
  ASSERT_FALSE(builtins.empty());
  const std::string builtin = builtins[0];
  EXPECT_NE(r.j()["builtin_sets"].dump().find("default"), std::string::npos);

  // refused names and members
  auto make = [&](const json& body) { return researcher_->post("/api/object-sets", body); };
  const json ok_members = json::array({{{"builtin", builtin}}, {{"object_id", crate}}});
  for (const std::string bad : {"default", "paper10", "all", "a,b"}) {
    r = make({{"name", bad}, {"members", ok_members}});
    EXPECT_EQ(r.status, 400) << bad << " " << r.body;
    EXPECT_EQ(r.error_field(), "name") << bad;
  }
  r = make({{"name", builtin}, {"members", ok_members}});
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "name");
  r = make({{"name", "mine"}, {"members", json::array({{{"builtin", "no_such_thing"}}})}});
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "members[0].builtin");
  r = make({{"name", "mine"},
            {"members", json::array({{{"builtin", builtin}}, {{"object_id", 4242}}})}});
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "members[1].object_id");
  r = make({{"name", "mine"}, {"members", json::array({{{"object", "crate"}, {"version", 7}}})}});
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "members[0].object");
  r = make({{"name", "mine"}, {"members", json::array()}});
  EXPECT_EQ(r.status, 400) << r.body;
  for (const json& bad_poses : {json("sideways"), json(true), json("")}) {
    r = make({{"name", "mine"}, {"members", ok_members}, {"poses", bad_poses}});
    EXPECT_EQ(r.status, 400) << r.body;
    EXPECT_EQ(r.error_field(), "poses") << r.body;
  }
  r = make(
      {{"name", "mine"}, {"members", json::array({{{"builtin", builtin}, {"object_id", crate}}})}});
  EXPECT_EQ(r.status, 400) << r.body;
  // two members with one scene name: the set is not kept
  r = make({{"name", "twice"},
            {"members", json::array({{{"object_id", crate}}, {{"object", "crate"}}})}});
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.error_field(), "members");
  EXPECT_TRUE(researcher_->get("/api/object-sets").j()["sets"].empty());

  // a good set
  r = make({{"name", "mine"},
            {"members", json::array({{{"builtin", builtin}}, {{"object", "crate"}}})}});
  ASSERT_EQ(r.status, 201) << r.body;
  json s = r.j()["set"];
  const std::int64_t set_id = s["id"];
  EXPECT_EQ(s["name"], "mine");
  ASSERT_EQ(s["members"].size(), 2u);
  EXPECT_EQ(s["members"][0]["builtin"], builtin);
  EXPECT_EQ(s["members"][1]["object_id"], crate);
  EXPECT_EQ(s["members"][1]["object_name"], "crate");
  EXPECT_EQ(s["members"][1]["object_version"], 1);
  ASSERT_EQ(s["objects"].size(), 2u);
  EXPECT_EQ(s["objects"][1], "crate");
  EXPECT_TRUE(s["problems"].is_array());
  EXPECT_EQ(s["poses"], "upright");  // the default
  r = make({{"name", "mine"}, {"members", ok_members}});
  EXPECT_EQ(r.status, 409) << r.body;
  r = make({{"name", "mine lying"}, {"members", ok_members}, {"poses", "varied"}});
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(r.j()["set"]["poses"], "varied");
  EXPECT_EQ(researcher_->del("/api/object-sets/" + r.j()["set"]["id"].dump()).status, 204);

  r = researcher_->get("/api/object-sets/" + std::to_string(set_id));
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.j()["set"]["objects"][1], "crate");
  r = researcher_->get("/api/object-sets");
  ASSERT_EQ(r.j()["sets"].size(), 1u);

  // the object cannot go while the set lists it
  r = researcher_->del("/api/objects/" + std::to_string(crate));
  EXPECT_EQ(r.status, 409) << r.body;
  EXPECT_EQ(r.error_code(), "conflict");
  EXPECT_NE(r.body.find("mine"), std::string::npos) << r.body;

  // an environment on the set: the set cannot go while it names it
  r = researcher_->post("/api/environments",
                        json{{"name", "library env"}, {"seed", 3}, {"object_set", "mine"}});
  ASSERT_EQ(r.status, 201) << r.body;
  r = researcher_->del("/api/object-sets/" + std::to_string(set_id));
  EXPECT_EQ(r.status, 409) << r.body;
  EXPECT_EQ(r.error_code(), "conflict");
}

TEST_F(ObjectRoutes, DeletingAnUnusedObjectOrSet) {
  Reply r = upload(archive_of(textured_box("crate"), Format::zip), "application/zip");
  ASSERT_EQ(r.status, 201) << r.body;
  const std::int64_t crate = r.j()["object"]["id"];
  r = researcher_->post("/api/object-sets",
                        json{{"name", "solo"}, {"members", json::array({{{"object_id", crate}}})}});
  ASSERT_EQ(r.status, 201) << r.body;
  const std::int64_t set_id = r.j()["set"]["id"];
  EXPECT_EQ(researcher_->del("/api/object-sets/" + std::to_string(set_id)).status, 204);
  EXPECT_EQ(researcher_->get("/api/object-sets/" + std::to_string(set_id)).status, 404);
  EXPECT_EQ(researcher_->del("/api/objects/" + std::to_string(crate)).status, 204);
  EXPECT_EQ(researcher_->get("/api/objects/" + std::to_string(crate)).status, 404);
  EXPECT_EQ(researcher_->get("/api/objects/" + std::to_string(crate) + "/previews/0").status, 404);
  EXPECT_EQ(stored_objects(), 0u);
}

TEST_F(ObjectRoutes, CsrfOriginAndRolesAreEnforced) {
  const std::string zip = archive_of(textured_box("crate"), Format::zip);
  // no CSRF token
  Reply r =
      researcher_->send("POST", "/api/objects", zip, {{"Content-Type", "application/zip"}}, false);
  EXPECT_EQ(r.status, 403) << r.body;
  EXPECT_EQ(r.error_code(), "csrf");
  // a wrong token
  r = researcher_->send("POST", "/api/objects", zip,
                        {{"Content-Type", "application/zip"}, {"X-CSRF-Token", "nope"}}, false);
  EXPECT_EQ(r.status, 403) << r.body;
  // a foreign Origin
  r = researcher_->send("POST", "/api/objects", zip,
                        {{"Content-Type", "application/zip"}, {"Origin", "http://evil.example"}});
  EXPECT_EQ(r.status, 403) << r.body;
  EXPECT_EQ(r.error_code(), "bad_origin");
  r = researcher_->send("POST", "/api/object-sets", json{{"name", "x"}}.dump(), {}, false);
  EXPECT_EQ(r.status, 403) << r.body;
  EXPECT_EQ(stored_objects(), 0u);
  // the page's own Origin passes
  r = researcher_->send("POST", "/api/objects", zip,
                        {{"Content-Type", "application/zip"}, {"Origin", origin()}});
  ASSERT_EQ(r.status, 201) << r.body;
  const std::int64_t id = r.j()["object"]["id"];

  // participants and anonymous callers
  ApiClient participant(server_->port());
  ASSERT_EQ(participant.login("participant", "correct horse battery").status, 200);
  r = participant.send("POST", "/api/objects", zip, {{"Content-Type", "application/zip"}});
  EXPECT_EQ(r.status, 403) << r.body;
  EXPECT_EQ(r.error_code(), "forbidden");
  EXPECT_EQ(participant.get("/api/objects").status, 403);
  EXPECT_EQ(participant.get("/api/objects/" + std::to_string(id) + "/previews/0").status, 403);
  EXPECT_EQ(participant.get("/api/object-sets").status, 403);
  EXPECT_EQ(participant.del("/api/objects/" + std::to_string(id)).status, 403);
  ApiClient anonymous(server_->port());
  EXPECT_EQ(anonymous.get("/api/objects").status, 401);
  EXPECT_EQ(stored_objects(), 1u);
}

}  // namespace
}  // namespace grasplab::lab
