// `grasplab learn` on bad input: clear errors naming the flag, exit code 2;
// and a small real run (generate -> runs -> evaluate without grasps).
#include "cli_learn.hpp"
#include "cli_run.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "test_db.hpp"

namespace grasplab::cli {
namespace {

using grasplab::testing::CliRun;

CliRun learn(std::vector<std::string> args) {
  return grasplab::testing::run_cli("learn", std::move(args), run_learn_command);
}

TEST(CliLearn, BadInputGivesExitCodeTwoAndNamesTheProblem) {
  CliRun r = learn({});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("usage"), std::string::npos);
  r = learn({"frobnicate"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown subcommand 'frobnicate'"), std::string::npos);
  r = learn({"build-models"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--db FILE is required"), std::string::npos);
  r = learn({"build-models", "--db", "/nonexistent/dir/lab.db"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--db: no database file"), std::string::npos);
  r = learn({"build-models", "--db", "x.db", "--colour", "red"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown option '--colour'"), std::string::npos);
  r = learn({"build-models", "--db"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--db needs a value"), std::string::npos);
  r = learn({"generate", "--db", "x.db", "--views", "0"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--views must be a number in 1 .. 500"), std::string::npos);
  r = learn({"generate", "--db", "x.db", "--views", "2.5"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--views must be a whole number"), std::string::npos);
  r = learn({"generate", "--db", "x.db", "--profile", "wizard"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--profile must be crowd or expert"), std::string::npos);
  r = learn({"generate", "--db", "x.db", "--objects", "12"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--objects must be"), std::string::npos);
  r = learn({"train-tree", "--db", "x.db", "--labels", "crowd"});
  EXPECT_EQ(r.code, 2);
  r = learn({"evaluate", "--db", "x.db"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--out DIR is required"), std::string::npos);
  r = learn({"evaluate", "--db", "x.db", "--out", "r", "--threads", "0"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--threads must be a number in 1 .. 16"), std::string::npos) << r.err;
  r = learn({"recognise", "--db", "x.db"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--cloud"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists("x.db")) << "bad usage creates nothing";
}

TEST(CliLearn, HelpPerSubcommand) {
  for (const char* sub : {"generate", "pairs", "train-tree", "build-models", "recognise",
                          "train-grasps", "evaluate", "runs"}) {
    CliRun r = learn({sub, "--help"});
    EXPECT_EQ(r.code, 0) << sub;
    EXPECT_NE(r.out.find(std::string("usage: grasplab learn ") + sub), std::string::npos);
    EXPECT_NE(r.out.find("--db"), std::string::npos) << sub;
  }
  EXPECT_EQ(learn({"--help"}).code, 0);
}

TEST(CliLearn, CorruptCloudAndEmptyDatabaseAreClearErrors) {
  trials::testing::TempDb db;
  ASSERT_TRUE(db.store);
  db.store.reset();
  const std::string pcd = (db.dir / "bad.pcd").string();
  std::ofstream(pcd) << "not a point cloud";
  CliRun r = learn({"recognise", "--db", db.path, "--cloud", pcd});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--cloud"), std::string::npos);
  r = learn({"build-models", "--db", db.path});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no labelled demonstrations"), std::string::npos);
  r = learn({"train-tree", "--db", db.path});
  EXPECT_EQ(r.code, 1);
  r = learn({"runs", "--db", db.path});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("build_models"), std::string::npos) << "failed runs are listed too";
  EXPECT_NE(r.out.find("failed"), std::string::npos);
}

TEST(CliLearn, GenerateThenEvaluateWritesAReport) {
  trials::testing::TempDb db;
  ASSERT_TRUE(db.store);
  db.store.reset();
  // the five property objects (half the simulator cost of the ten), named
  // as the crowd study by id (the first study of a fresh database)
  CliRun r = learn({"generate", "--db", db.path, "--objects", "properties", "--views", "3",
                    "--attempts", "3", "--profile", "crowd", "--no-images", "--seed", "3"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("simulated crowd (properties)"), std::string::npos);
  EXPECT_NE(r.err.find("demonstrations 15/15"), std::string::npos) << "progress on stderr";
  const std::string out = (db.dir / "report").string();
  r = learn({"evaluate", "--db", db.path, "--out", out, "--no-grasps", "--iterations", "2",
             "--max-pairs", "20", "--similar-pairs", "10", "--crowd-study", "1"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("recognition, 10 objects"), std::string::npos) << r.out;
  // the tree is trained on both kinds: similar-object pairs are wrong merges
  EXPECT_NE(r.out.find("merge tree false positive rate"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("merge pairs (ground truth)"), std::string::npos) << "progress";
  std::ifstream md(out + "/report.md");
  std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("repeated random sub-sampling"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(out + "/confusion_subsampling.svg"));
  r = learn({"runs", "--db", db.path});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("evaluate"), std::string::npos);
  EXPECT_NE(r.out.find("succeeded"), std::string::npos);
}

}  // namespace
}  // namespace grasplab::cli
