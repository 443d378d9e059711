// The object library on both backends: versions, files byte for byte,
// previews, object sets and the rules that keep an object in use.
#include <gtest/gtest.h>

#include <thread>

#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::Backend;
using testing::TestDb;

std::vector<std::uint8_t> bytes_of(const std::string& s) {
  return {s.begin(), s.end()};
}

std::vector<std::uint8_t> png(std::uint8_t tag) {
  std::vector<std::uint8_t> p = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', tag, 0, 0xff};
  return p;
}

NewLibraryObject make_object(const std::string& name, const std::string& obj_text) {
  NewLibraryObject o;
  o.name = name;
  o.description_file = "mug.json";
  o.description_json = R"({"name":")" + name + R"(","visual":"mesh/mug.obj","mass":0.3})";
  o.files = {{"mug.json", bytes_of(o.description_json)},
             {"mesh/mug.obj", bytes_of(obj_text)},
             {"mesh/tex.png", {0, 1, 2, 255, 0, 7}}};
  o.extent_m = {0.08, 0.09, 0.1};
  o.mass_kg = 0.3;
  o.hull_count = 2;
  o.previews = {png(1), png(2), png(3), png(4)};
  o.created_at_ms = 42;
  return o;
}

class ObjectLibraryTest : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override {
    GL_REQUIRE_PG(GetParam());
    store_ = db_.open();
    ASSERT_NE(store_, nullptr);
  }
  ObjectLibraryRepository& lib() { return store_->objects(); }
  TestDb db_{GetParam()};
  std::unique_ptr<Store> store_;
};

TEST_P(ObjectLibraryTest, ObjectsRoundTripWithFilesAndPreviews) {
  auto a = lib().add_object(make_object("mug", "v 0 0 0\n"));
  ASSERT_TRUE(a.ok()) << a.error().to_string();
  EXPECT_EQ(a->name, "mug");
  EXPECT_EQ(a->version, 1);
  EXPECT_EQ(a->file_count, 3);
  EXPECT_EQ(a->preview_count, 4);
  EXPECT_DOUBLE_EQ(a->extent_m.y, 0.09);
  EXPECT_DOUBLE_EQ(a->mass_kg, 0.3);
  EXPECT_EQ(a->hull_count, 2);
  EXPECT_EQ(a->description_file, "mug.json");
  const NewLibraryObject src = make_object("mug", "v 0 0 0\n");
  std::int64_t total = 0;
  for (const auto& f : src.files) total += static_cast<std::int64_t>(f.bytes.size());
  EXPECT_EQ(a->total_bytes, total);

  auto files = lib().object_files(a->id);
  ASSERT_TRUE(files.ok()) << files.error().to_string();
  ASSERT_EQ(files->size(), 3u);  // in path order
  EXPECT_EQ((*files)[0].path, "mesh/mug.obj");
  EXPECT_EQ((*files)[0].bytes, bytes_of("v 0 0 0\n"));
  EXPECT_EQ((*files)[1].path, "mesh/tex.png");
  EXPECT_EQ((*files)[1].bytes, (std::vector<std::uint8_t>{0, 1, 2, 255, 0, 7}));  // byte for byte
  EXPECT_EQ((*files)[2].path, "mug.json");

  for (int n = 0; n < 4; ++n) {
    auto p = lib().object_preview(a->id, n);
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(*p, png(static_cast<std::uint8_t>(n + 1)));
  }
  EXPECT_EQ(lib().object_preview(a->id, 4).error().code, "not_found");
  EXPECT_EQ(lib().get_object(a->id + 100).error().code, "not_found");
  EXPECT_EQ(lib().object_files(a->id + 100).error().code, "not_found");
}

TEST_P(ObjectLibraryTest, ANewUploadOfANameIsANewVersionAndTheOldOneStays) {
  auto v1 = lib().add_object(make_object("mug", "v 1 1 1\n"));
  auto v2 = lib().add_object(make_object("mug", "v 2 2 2\n"));
  auto other = lib().add_object(make_object("box", "v 3 3 3\n"));
  ASSERT_TRUE(v1.ok() && v2.ok() && other.ok());
  EXPECT_EQ(v2->version, 2);
  EXPECT_EQ(other->version, 1);
  EXPECT_EQ(lib().find_object("mug", std::nullopt)->id, v2->id);
  EXPECT_EQ(lib().find_object("mug", 1)->id, v1->id);
  EXPECT_EQ(lib().find_object("mug", 3).error().code, "not_found");
  EXPECT_EQ(lib().find_object("cup", std::nullopt).error().code, "not_found");
  EXPECT_EQ(lib().object_files(v1->id)->at(0).bytes, bytes_of("v 1 1 1\n"));
  auto all = lib().list_objects();
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all->size(), 3u);  // by name then version
  EXPECT_EQ((*all)[0].name, "box");
  EXPECT_EQ((*all)[1].version, 1);
  EXPECT_EQ((*all)[2].version, 2);
}

TEST_P(ObjectLibraryTest, ConcurrentUploadsOfOneNameGetDistinctVersions) {
  // Separate stores (connections) on the same database, as two server threads.
  constexpr int kWriters = 4;
  std::vector<std::unique_ptr<Store>> stores;
  for (int i = 0; i < kWriters; ++i) {
    stores.push_back(db_.open());
    ASSERT_NE(stores.back(), nullptr);
  }
  std::vector<std::int64_t> versions(kWriters, 0);
  std::vector<std::thread> threads;
  for (int i = 0; i < kWriters; ++i)
    threads.emplace_back([&, i] {
      auto r = stores[static_cast<std::size_t>(i)]->objects().add_object(
          make_object("mug", "v " + std::to_string(i) + " 0 0\n"));
      if (r.ok()) versions[static_cast<std::size_t>(i)] = r->version;
    });
  for (auto& t : threads) t.join();
  std::sort(versions.begin(), versions.end());
  EXPECT_EQ(versions, (std::vector<std::int64_t>{1, 2, 3, 4}));
}

TEST_P(ObjectLibraryTest, BadObjectsAreRefusedNamingTheField) {
  auto expect_field = [&](NewLibraryObject o, const std::string& field) {
    auto r = lib().add_object(o);
    ASSERT_FALSE(r.ok()) << field;
    EXPECT_EQ(r.error().code, "invalid_argument") << field;
    EXPECT_EQ(r.error().field, field) << r.error().to_string();
  };
  NewLibraryObject o = make_object("mug", "v\n");
  o.name = "Mug Cup";
  expect_field(o, "name");
  o = make_object("mug", "v\n");
  o.files.push_back({"../escape.obj", {1}});
  expect_field(o, "files[3]");
  o = make_object("mug", "v\n");
  o.files.push_back({"/abs.obj", {1}});
  expect_field(o, "files[3]");
  o = make_object("mug", "v\n");
  o.files.push_back({"mesh/mug.obj", {1}});
  expect_field(o, "files[3]");  // twice
  o = make_object("mug", "v\n");
  o.description_file = "other.json";
  expect_field(o, "description_file");
  o = make_object("mug", "v\n");
  o.mass_kg = 0;
  expect_field(o, "mass_kg");
  o = make_object("mug", "v\n");
  o.extent_m.z = -1;
  expect_field(o, "extent_m");
  o = make_object("mug", "v\n");
  o.previews[1] = {1, 2, 3};
  expect_field(o, "previews[1]");
  o = make_object("mug", "v\n");
  o.files.clear();
  expect_field(o, "files");
  EXPECT_TRUE(lib().list_objects()->empty());  // nothing half-written
}

TEST_P(ObjectLibraryTest, SetsListBuiltinAndLibraryMembersInOrder) {
  auto mug = lib().add_object(make_object("mug", "v\n"));
  ASSERT_TRUE(mug.ok());
  NewObjectSet s;
  s.name = "my objects";
  s.members = {{"cereal_box", std::nullopt, {}, 0}, {std::nullopt, mug->id, {}, 0}};
  s.created_at_ms = 7;
  auto set = lib().create_set(s);
  ASSERT_TRUE(set.ok()) << set.error().to_string();
  ASSERT_EQ(set->members.size(), 2u);
  EXPECT_EQ(*set->members[0].builtin, "cereal_box");
  EXPECT_EQ(*set->members[1].object_id, mug->id);
  EXPECT_EQ(set->members[1].object_name, "mug");
  EXPECT_EQ(set->members[1].object_version, 1);
  EXPECT_EQ(lib().find_set("my objects")->id, set->id);
  EXPECT_FALSE(lib().find_set("my objects")->varied_poses);  // upright unless asked
  EXPECT_EQ(lib().find_set("nope").error().code, "not_found");
  EXPECT_EQ(lib().list_sets()->size(), 1u);
  NewObjectSet varied = s;
  varied.name = "lying about";
  varied.varied_poses = true;
  auto vset = lib().create_set(varied);
  ASSERT_TRUE(vset.ok()) << vset.error().to_string();
  EXPECT_TRUE(vset->varied_poses);
  EXPECT_TRUE(lib().get_set(vset->id)->varied_poses);
  EXPECT_TRUE(lib().find_set("lying about")->varied_poses);
  ASSERT_TRUE(lib().delete_set(vset->id).ok());

  EXPECT_EQ(lib().create_set(s).error().code, "conflict");  // name taken
  NewObjectSet bad = s;
  bad.name = "bad";
  bad.members = {{"mug", mug->id, {}, 0}};
  EXPECT_EQ(lib().create_set(bad).error().field, "members[0]");
  bad.members = {{std::nullopt, mug->id + 99, {}, 0}};
  auto missing = lib().create_set(bad);
  EXPECT_EQ(missing.error().code, "not_found");
  EXPECT_EQ(missing.error().field, "members[0]");
  bad.name = "a@b";
  bad.members = {{"mug", std::nullopt, {}, 0}};
  EXPECT_EQ(lib().create_set(bad).error().field, "name");
  bad.name = "empty";
  bad.members.clear();
  EXPECT_EQ(lib().create_set(bad).error().field, "members");
}

TEST_P(ObjectLibraryTest, ObjectsAndSetsInUseCannotBeDeleted) {
  auto mug = lib().add_object(make_object("mug", "v\n"));
  auto lone = lib().add_object(make_object("lone", "v\n"));
  ASSERT_TRUE(mug.ok() && lone.ok());
  NewObjectSet s;
  s.name = "study set";
  s.members = {{std::nullopt, mug->id, {}, 0}};
  auto set = lib().create_set(s);
  ASSERT_TRUE(set.ok());

  // In a set nobody uses: refused, naming the set.
  auto st = lib().delete_object(mug->id);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().code, "conflict");
  EXPECT_NE(st.error().message.find("study set"), std::string::npos) << st.error().message;

  // Used by an environment: the set cannot go and the message names the environment.
  ASSERT_TRUE(store_->environments().create({"lab-1", "study set", 3, 10}).ok());
  st = lib().delete_object(mug->id);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("lab-1"), std::string::npos) << st.error().message;
  st = lib().delete_set(set->id);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().code, "conflict");
  EXPECT_NE(st.error().message.find("lab-1"), std::string::npos);
  EXPECT_TRUE(lib().object_files(mug->id).ok());  // still all there

  // An object in no set goes, with its files and previews.
  ASSERT_TRUE(lib().delete_object(lone->id).ok());
  EXPECT_EQ(lib().get_object(lone->id).error().code, "not_found");
  EXPECT_EQ(lib().object_preview(lone->id, 0).error().code, "not_found");
  EXPECT_EQ(lib().delete_object(lone->id).error().code, "not_found");
}

TEST_P(ObjectLibraryTest, AnUnusedSetAndThenItsObjectCanBeDeleted) {
  auto mug = lib().add_object(make_object("mug", "v\n"));
  ASSERT_TRUE(mug.ok());
  NewObjectSet s;
  s.name = "tmp";
  s.members = {{std::nullopt, mug->id, {}, 0}};
  auto set = lib().create_set(s);
  ASSERT_TRUE(set.ok());
  ASSERT_TRUE(lib().delete_set(set->id).ok());
  EXPECT_EQ(lib().get_set(set->id).error().code, "not_found");
  ASSERT_TRUE(lib().delete_object(mug->id).ok());
  EXPECT_TRUE(lib().list_objects()->empty());
}

INSTANTIATE_TEST_SUITE_P(, ObjectLibraryTest,
                         ::testing::Values(Backend::sqlite, Backend::postgresql),
                         testing::backend_name);

}  // namespace
}  // namespace grasplab::storage
