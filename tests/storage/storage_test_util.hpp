// Shared fixtures of the storage tests: a fresh database of either backend
// (a SQLite file in a temporary directory, or a new database in the test's
// PostgreSQL cluster), and builders for the rows a demonstration needs.
#pragma once

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <random>
#include <string>

#include "grasplab/storage/pg_store.hpp"
#include "grasplab/storage/sqlite_store.hpp"
#include "grasplab/storage/store.hpp"
#include "pg_test_cluster.hpp"

namespace grasplab::storage::testing {

// A unique temporary directory, removed at destruction.
class TempDir {
 public:
  TempDir() {
    std::string tmpl =
        (std::filesystem::temp_directory_path() / "grasplab_storage_XXXXXX").string();
    char* p = mkdtemp(tmpl.data());
    if (p) path_ = p;
  }
  ~TempDir() {
    std::error_code ec;
    if (!path_.empty()) std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

inline std::unique_ptr<Store> open_or_die(const std::string& path, SqliteOptions o = {}) {
  auto r = open_sqlite_store(path, o);
  if (!r.ok()) {
    ADD_FAILURE() << "open " << path << ": " << r.error().to_string();
    return nullptr;
  }
  return std::move(r).value();
}

// A fresh, empty database of one backend for one test.
class TestDb {
 public:
  explicit TestDb(Backend b, const std::string& file = "lab.db") : backend_(b) {
    if (b == Backend::sqlite) {
      location_ = "sqlite:" + dir_.file(file);
    } else {
      location_ = new_pg_database(&error_);
    }
  }
  Backend backend() const { return backend_; }
  // "" when the database could not be made (the PostgreSQL cluster failed).
  const std::string& error() const { return error_; }
  const std::string& location() const { return location_; }
  std::string sqlite_path() const { return location_.substr(7); }
  const TempDir& dir() const { return dir_; }

  std::unique_ptr<Store> open(const StoreOptions& o = {}) const {
    if (!error_.empty()) {
      ADD_FAILURE() << "PostgreSQL test cluster: " << error_;
      return nullptr;
    }
    auto r = open_store(location_, o);
    if (!r.ok()) {
      ADD_FAILURE() << "open " << redact_location(location_) << ": " << r.error().to_string();
      return nullptr;
    }
    return std::move(r).value();
  }

  // Raw SQL beside the Store (a second connection); true when it succeeded.
  bool exec_raw(const std::string& sql) const {
    if (backend_ == Backend::postgresql) return pg_exec(location_, sql);
    sqlite3* raw = nullptr;
    if (sqlite3_open(sqlite_path().c_str(), &raw) != SQLITE_OK) {
      sqlite3_close(raw);
      return false;
    }
    const bool ok = sqlite3_exec(raw, sql.c_str(), nullptr, nullptr, nullptr) == SQLITE_OK;
    sqlite3_close(raw);
    return ok;
  }

 private:
  Backend backend_;
  TempDir dir_;
  std::string location_, error_;
};

// Ids of the rows a participant session needs.
struct SessionFixture {
  std::int64_t user_id = 0, study_id = 0, condition_id = 0, environment_id = 0, session_id = 0;
};

inline SessionFixture make_session(Store& s, const std::string& suffix = "a") {
  SessionFixture f;
  NewUser u;
  u.username = "participant_" + suffix;
  u.email = "p_" + suffix + "@example.org";
  u.created_at_ms = 1000;
  auto user = s.users().create(u);
  EXPECT_TRUE(user.ok()) << user.error().to_string();
  f.user_id = user->id;
  NewStudy ns;
  ns.name = "study " + suffix;
  ns.created_at_ms = 1000;
  auto study = s.studies().create_study(ns);
  EXPECT_TRUE(study.ok()) << study.error().to_string();
  f.study_id = study->id;
  auto cond = s.studies().create_condition({f.study_id, "full", FeedbackLevel::full, "default"});
  EXPECT_TRUE(cond.ok()) << cond.error().to_string();
  f.condition_id = cond->id;
  auto env = s.environments().create({"env " + suffix, "default", 42, 1000});
  EXPECT_TRUE(env.ok()) << env.error().to_string();
  f.environment_id = env->id;
  NewParticipantSession ps;
  ps.user_id = f.user_id;
  ps.study_id = f.study_id;
  ps.condition_id = f.condition_id;
  ps.environment_id = f.environment_id;
  ps.started_at_ms = 2000;
  auto session = s.sessions().start(ps);
  EXPECT_TRUE(session.ok()) << session.error().to_string();
  f.session_id = session->id;
  return f;
}

// A demonstration with a deterministic cloud of n points (seeded), a fake
// but well-formed JPEG payload of jpeg_bytes, and ground truth.
inline NewDemonstration make_demo(std::int64_t session_id, std::uint32_t seed, std::size_t n = 500,
                                  std::size_t jpeg_bytes = 2000) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> pos(-0.1f, 0.1f);
  NewDemonstration d;
  d.session_id = session_id;
  d.time_ms = 10'000 + seed;
  d.label = "object_" + std::to_string(seed);
  d.arm = seed % 2 ? Arm::left : Arm::right;
  d.gripper_pose.position = {0.6, 0.1 * (seed % 5), 0.8};
  d.gripper_pose.orientation = {0.7071067811865476, 0, 0.7071067811865476, 0};
  d.left_finger.rows = 5;
  d.left_finger.cols = 3;
  d.right_finger.rows = 5;
  d.right_finger.cols = 3;
  for (int i = 0; i < 15; ++i) {
    d.left_finger.values.push_back(0.1f * static_cast<float>(i) + static_cast<float>(seed % 7));
    d.right_finger.values.push_back(0.2f * static_cast<float>(i));
  }
  d.cloud.frame = "base_link";
  d.cloud.points.resize(n);
  for (auto& p : d.cloud.points) {
    p.x = 0.7f + pos(rng);
    p.y = pos(rng);
    p.z = 0.75f + pos(rng);
    p.r = static_cast<std::uint8_t>(rng());
    p.g = static_cast<std::uint8_t>(rng());
    p.b = static_cast<std::uint8_t>(rng());
  }
  // jpeg_bytes == 0: no image; otherwise SOI marker, random body, EOI marker.
  if (jpeg_bytes >= 4) {
    d.head_image_jpeg.assign(jpeg_bytes, 0);
    d.head_image_jpeg[0] = 0xff;
    d.head_image_jpeg[1] = 0xd8;
    d.head_image_jpeg[2] = 0xff;
    for (std::size_t i = 3; i + 2 < jpeg_bytes; ++i)
      d.head_image_jpeg[i] = static_cast<std::uint8_t>(rng());
    d.head_image_jpeg[jpeg_bytes - 2] = 0xff;
    d.head_image_jpeg[jpeg_bytes - 1] = 0xd9;
  }
  GroundTruth g;
  g.object_id = "obj" + std::to_string(seed % 10);
  g.object_name = "bowl";
  g.object_pose.position = {0.7, 0.0, 0.75};
  d.ground_truth = g;
  return d;
}

}  // namespace grasplab::storage::testing
