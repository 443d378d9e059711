// Exports read back: demonstration PCD + JSON, CSV parsed with an RFC 4180
// reader, the study archive listed and unpacked with tar(1).
#include "grasplab/storage/export.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "grasplab/core/pcd.hpp"
#include "storage_test_util.hpp"

namespace grasplab::storage {
namespace {

using testing::make_demo;
using testing::make_session;
using testing::open_or_die;
using testing::TempDir;

// RFC 4180 reader: records of fields; quoted fields may hold , " CR LF.
std::vector<std::vector<std::string>> parse_csv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> row;
  std::string field;
  bool quoted = false, any = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
        field += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        field += c;
      }
      continue;
    }
    if (c == '"') {
      quoted = true;
      any = true;
    } else if (c == ',') {
      row.push_back(field);
      field.clear();
      any = true;
    } else if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') {
      row.push_back(field);
      rows.push_back(row);
      row.clear();
      field.clear();
      any = false;
      ++i;
    } else {
      field += c;
      any = true;
    }
  }
  if (any) {
    row.push_back(field);
    rows.push_back(row);
  }
  return rows;
}

std::string read_file(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

class ExportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    store_ = open_or_die(dir_.file("x.db"));
    ASSERT_NE(store_, nullptr);
    f_ = make_session(*store_, "one");
    // A second participant in a second condition of the same study.
    cond2_ = store_->studies()
                 .create_condition({f_.study_id, "none, \"quiet\"", FeedbackLevel::none, "default"})
                 ->id;
    user2_ = store_->users().create({.username = "two"})->id;
    session2_ = store_->sessions()
                    .start({user2_, f_.study_id, cond2_, f_.environment_id, {}, {}, 3000})
                    ->id;
    ASSERT_TRUE(store_->sessions().update_progress(f_.session_id, 290, {3, 1, 2, 2}).ok());
    ASSERT_TRUE(store_->sessions().update_progress(session2_, 0, {1, 4, 0, 0}).ok());
    ASSERT_TRUE(store_->events()
                    .append({f_.session_id, 10, "pickup_succeeded", R"({"object":"bowl"})"})
                    .ok());
    ASSERT_TRUE(
        store_->events().append({session2_, 11, "label", "{\"text\":\"a, \\\"b\\\"\\nc\"}"}).ok());
    demo_ = *store_->demonstrations().add(make_demo(f_.session_id, 7, 3000, 5000));
    demo2_ = *store_->demonstrations().add(make_demo(session2_, 8, 100, 0));
  }
  TempDir dir_;
  std::unique_ptr<Store> store_;
  testing::SessionFixture f_;
  std::int64_t cond2_ = 0, user2_ = 0, session2_ = 0, demo_ = 0, demo2_ = 0;
};

TEST_F(ExportTest, DemonstrationAsPcdAndJson) {
  const auto out = dir_.path() / "demo";
  ASSERT_TRUE(export_demonstration(*store_, demo_, out).ok());
  const std::string base = "demonstration_" + std::to_string(demo_);
  auto cloud = decode_pcd(read_file(out / (base + ".pcd")));
  ASSERT_TRUE(cloud.ok()) << cloud.error().to_string();
  auto stored = store_->demonstrations().get(demo_);
  ASSERT_EQ(cloud->points.size(), stored->cloud.points.size());
  EXPECT_EQ(cloud->points[42].x, stored->cloud.points[42].x);
  EXPECT_EQ(cloud->points[42].r, stored->cloud.points[42].r);
  EXPECT_EQ(cloud->frame, "base_link");
  auto meta = nlohmann::json::parse(read_file(out / (base + ".json")));
  EXPECT_EQ(meta["id"], demo_);
  EXPECT_EQ(meta["label"], "object_7");
  EXPECT_EQ(meta["gripper_pose"]["frame"], "base_link");
  EXPECT_DOUBLE_EQ(meta["gripper_pose"]["orientation"]["w"].get<double>(), 0.7071067811865476);
  EXPECT_EQ(meta["left_finger"]["values"].size(), 15u);
  EXPECT_EQ(meta["ground_truth"]["object_name"], "bowl");
  EXPECT_EQ(meta["cloud"]["points"], 3000);
  EXPECT_EQ(read_file(out / (base + ".jpg")).size(), 5000u);
  EXPECT_EQ(export_demonstration(*store_, 9999, out).error().code, "not_found");
}

TEST_F(ExportTest, EventLogCsvQuotesPerRfc4180) {
  std::ostringstream csv;
  ASSERT_TRUE(export_events_csv(*store_, f_.study_id, csv).ok());
  auto rows = parse_csv(csv.str());
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0][0], "event_id");
  ASSERT_EQ(rows[1].size(), 8u);  // ..., payload_json, platform_pid
  EXPECT_EQ(rows[0][7], "platform_pid");
  EXPECT_EQ(rows[1][7], "");  // a participant without platform ids
  EXPECT_EQ(rows[1][5], "pickup_succeeded");
  EXPECT_EQ(rows[1][6], R"({"object":"bowl"})");
  EXPECT_EQ(rows[2][2], std::to_string(user2_));
  EXPECT_EQ(rows[2][3], std::to_string(cond2_));
  EXPECT_EQ(nlohmann::json::parse(rows[2][6])["text"], "a, \"b\"\nc");
  EXPECT_EQ(csv_field("plain"), "plain");
  EXPECT_EQ(csv_field("a,b"), "\"a,b\"");
  EXPECT_EQ(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
  std::ostringstream none;
  EXPECT_EQ(export_events_csv(*store_, 999, none).error().code, "not_found");
}

TEST_F(ExportTest, ParticipantMetricsCsvHasPaperMeasures) {
  std::ostringstream csv;
  ASSERT_TRUE(export_participant_metrics_csv(*store_, f_.study_id, csv).ok());
  auto rows = parse_csv(csv.str());
  ASSERT_EQ(rows.size(), 3u);
  ASSERT_EQ(rows[0].size(), 17u);  // the paper's measures, then the platform columns
  EXPECT_EQ(rows[0][13], "platform_pid");
  EXPECT_EQ(rows[1][13], "");
  EXPECT_EQ(rows[0][10], "correct_placement_rate");
  const auto& one = rows[1];
  EXPECT_EQ(one[1], "participant_one");
  EXPECT_EQ(one[4], "full");
  EXPECT_EQ(one[6], "3");
  EXPECT_EQ(one[7], "1");
  EXPECT_EQ(one[8], "2");
  EXPECT_EQ(one[9], "2");
  EXPECT_DOUBLE_EQ(std::stod(one[10]), 0.5);
  EXPECT_EQ(one[11], "290");
  const auto& two = rows[2];
  EXPECT_EQ(two[3], "none, \"quiet\"");  // quoted name read back intact
  EXPECT_EQ(two[4], "none");
  EXPECT_EQ(two[10], "");  // nothing placed: no rate
}

TEST_F(ExportTest, StudyArchiveListsAndUnpacksWithTar) {
  if (run("command -v tar").empty()) GTEST_SKIP() << "tar(1) not installed";
  const auto archive = dir_.path() / "study.tar.gz";
  ASSERT_TRUE(export_study_archive(*store_, f_.study_id, archive).ok());
  EXPECT_FALSE(std::filesystem::exists(archive.string() + ".partial"));
  const std::string listing = run("tar -tzf '" + archive.string() + "'");
  const std::string root = "study_" + std::to_string(f_.study_id) + "/";
  for (const std::string name :
       {"study.json", "conditions.csv", "sessions.csv", "events.csv", "metrics.csv",
        "participants.csv"})
    EXPECT_NE(listing.find(root + name), std::string::npos) << name << " missing in\n" << listing;
  const std::string d1 = root + "demonstrations/demonstration_" + std::to_string(demo_);
  EXPECT_NE(listing.find(d1 + ".pcd"), std::string::npos);
  EXPECT_NE(listing.find(d1 + ".json"), std::string::npos);
  EXPECT_NE(listing.find(d1 + ".jpg"), std::string::npos);
  const std::string d2 = root + "demonstrations/demonstration_" + std::to_string(demo2_);
  EXPECT_NE(listing.find(d2 + ".pcd"), std::string::npos);
  EXPECT_EQ(listing.find(d2 + ".jpg"), std::string::npos);  // it has no image

  const auto out = dir_.path() / "unpacked";
  std::filesystem::create_directories(out);
  run("tar -xzf '" + archive.string() + "' -C '" + out.string() + "'");
  auto cloud = decode_pcd(read_file(out / (d1 + ".pcd")));
  ASSERT_TRUE(cloud.ok());
  EXPECT_EQ(cloud->points.size(), 3000u);
  auto study = nlohmann::json::parse(read_file(out / (root + "study.json")));
  EXPECT_EQ(study["conditions"].size(), 2u);
  EXPECT_EQ(study["session_length_s"], 1200);
  auto sessions = parse_csv(read_file(out / (root + "sessions.csv")));
  EXPECT_EQ(sessions.size(), 3u);
  EXPECT_EQ(parse_csv(read_file(out / (root + "events.csv"))).size(), 3u);

  EXPECT_EQ(export_study_archive(*store_, 999, dir_.path() / "none.tar.gz").error().code,
            "not_found");
  EXPECT_FALSE(std::filesystem::exists(dir_.path() / "none.tar.gz"));
  EXPECT_EQ(
      export_study_archive(*store_, f_.study_id, dir_.path() / "no/dir/x.tar.gz").error().code,
      "io_error");
}

}  // namespace
}  // namespace grasplab::storage
