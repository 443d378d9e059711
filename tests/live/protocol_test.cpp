// grasplab.v1 text messages: every command valid, every kind of bad input
// answered with an error naming op, id and field; the rate limiter.
#include "grasplab/live/protocol.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>

namespace grasplab::live {
namespace {

using nlohmann::json;

ProtocolError bad(std::string_view text) {
  ParsedCommand p = parse_command(text);
  EXPECT_FALSE(p.command.has_value()) << text;
  return p.error;
}

Command good(std::string_view text) {
  ParsedCommand p = parse_command(text);
  EXPECT_TRUE(p.command.has_value()) << text << " -> " << p.error.error.to_string();
  return p.command.value_or(Command{});
}

const char* kTarget =
    R"({"type":"set_gripper_target","id":7,"arm":"left","position":{"x":0.6,"y":0.2,"z":0.9},)"
    R"("orientation":{"w":2,"x":0,"y":0,"z":0},"frame":"base_link"})";

TEST(Protocol, EveryCommandParses) {
  Command c = good(kTarget);
  EXPECT_EQ(c.type, CommandType::kSetGripperTarget);
  EXPECT_EQ(c.id, 7);
  EXPECT_EQ(c.arm, sim::Arm::kLeft);
  EXPECT_DOUBLE_EQ(c.target.position.z, 0.9);
  EXPECT_DOUBLE_EQ(c.target.orientation.w, 1.0);  // normalised
  EXPECT_EQ(c.target.frame, "base_link");

  c = good(R"({"type":"gripper","id":1,"arm":"right","action":"close"})");
  EXPECT_EQ(c.type, CommandType::kGripper);
  EXPECT_TRUE(c.close);
  EXPECT_EQ(c.arm, sim::Arm::kRight);
  c = good(R"({"type":"head","id":2,"pan_steps":-5,"tilt_steps":5})");
  EXPECT_EQ(c.pan_steps, -5);
  EXPECT_EQ(c.tilt_steps, 5);
  c = good(R"({"type":"select_camera","id":3,"camera":"right_forearm","fps":30,"quality":10})");
  EXPECT_EQ(c.camera, sim::CameraId::kRightForearm);
  EXPECT_EQ(c.fps, 30);
  EXPECT_EQ(c.quality, 10);
  c = good(R"({"type":"select_camera","id":3,"camera":"head"})");
  EXPECT_EQ(c.fps, 15);  // defaults
  c = good(R"({"type":"label","id":4,"text":"Tasse à café"})");
  EXPECT_EQ(c.text, "Tasse à café");
  c = good(R"({"type":"instructions","id":5,"visible":true})");
  EXPECT_TRUE(c.visible);
  c = good(R"({"type":"heartbeat","id":9007199254740991})");
  EXPECT_EQ(c.type, CommandType::kHeartbeat);
}

TEST(Protocol, FrameAckParsesAndIsBounded) {
  Command c = good(R"({"type":"frame_ack","id":3,"camera":"left_forearm","seq":4294967295})");
  EXPECT_EQ(c.type, CommandType::kFrameAck);
  EXPECT_EQ(c.camera, sim::CameraId::kLeftForearm);
  EXPECT_EQ(c.seq, 4294967295u);
  ProtocolError e = bad(R"({"type":"frame_ack","id":3,"camera":"head","seq":0})");
  EXPECT_EQ(e.error.code, "out_of_range");
  EXPECT_EQ(e.error.field, "seq");
  EXPECT_EQ(bad(R"({"type":"frame_ack","id":3,"camera":"head","seq":4294967296})").error.code,
            "out_of_range");
  EXPECT_EQ(bad(R"({"type":"frame_ack","id":3,"camera":"head"})").error.code, "missing_field");
  EXPECT_EQ(bad(R"({"type":"frame_ack","id":3,"camera":"tail","seq":1})").error.field, "camera");
  EXPECT_EQ(bad(R"({"type":"frame_ack","id":3,"camera":"head","seq":1,"x":1})").error.code,
            "unknown_field");
  EXPECT_FALSE(c.clouds);
}

// An object-cloud frame's ack: kind "clouds" and no camera.
TEST(Protocol, FrameAckOfCloudsNamesNoCamera) {
  Command c = good(R"({"type":"frame_ack","id":4,"kind":"clouds","seq":7})");
  EXPECT_TRUE(c.clouds);
  EXPECT_EQ(c.seq, 7u);
  c = good(R"({"type":"frame_ack","id":4,"kind":"camera","camera":"head","seq":7})");
  EXPECT_FALSE(c.clouds);
  ProtocolError e = bad(R"({"type":"frame_ack","id":4,"kind":"clouds","camera":"head","seq":7})");
  EXPECT_EQ(e.error.code, "unknown_field");
  EXPECT_EQ(e.error.field, "camera");
  e = bad(R"({"type":"frame_ack","id":4,"kind":"depth","seq":7})");
  EXPECT_EQ(e.error.code, "out_of_range");
  EXPECT_EQ(e.error.field, "kind");
  EXPECT_EQ(bad(R"({"type":"frame_ack","id":4,"kind":2,"seq":7})").error.field, "kind");
  EXPECT_EQ(bad(R"({"type":"frame_ack","id":4,"kind":"clouds"})").error.field, "seq");
}

TEST(Protocol, MalformedJsonAndNonObjects) {
  EXPECT_EQ(bad("{\"type\":").error.code, "bad_json");
  EXPECT_EQ(bad("not json").error.field, "message");
  EXPECT_EQ(bad("[1,2]").error.code, "wrong_type");
  EXPECT_EQ(bad("\"heartbeat\"").error.code, "wrong_type");
  EXPECT_EQ(bad("{\"type\":\"heartbeat\",\"id\":1,\"x\":\xff}").error.code, "bad_json");
}

TEST(Protocol, UnknownTypeAndMissingType) {
  ProtocolError e = bad(R"({"type":"fly","id":3})");
  EXPECT_EQ(e.error.code, "unknown_type");
  EXPECT_EQ(e.error.field, "type");
  ASSERT_TRUE(e.id.has_value());
  EXPECT_EQ(*e.id, 3);  // the id is named even then
  e = bad(R"({"id":3})");
  EXPECT_EQ(e.error.code, "missing_field");
  EXPECT_EQ(e.error.field, "type");
  EXPECT_EQ(bad(R"({"type":5,"id":3})").error.code, "wrong_type");
}

TEST(Protocol, IdIsRequiredAndBounded) {
  ProtocolError e = bad(R"({"type":"heartbeat"})");
  EXPECT_EQ(e.op, "heartbeat");
  EXPECT_EQ(e.error.field, "id");
  EXPECT_EQ(bad(R"({"type":"heartbeat","id":-1})").error.code, "out_of_range");
  EXPECT_EQ(bad(R"({"type":"heartbeat","id":9007199254740992})").error.code, "out_of_range");
  EXPECT_EQ(bad(R"({"type":"heartbeat","id":"7"})").error.code, "wrong_type");
  EXPECT_EQ(bad(R"({"type":"heartbeat","id":1.5})").error.code, "wrong_type");
}

TEST(Protocol, UnknownFieldsAreNamed) {
  ProtocolError e = bad(R"({"type":"heartbeat","id":1,"extra":true})");
  EXPECT_EQ(e.error.code, "unknown_field");
  EXPECT_EQ(e.error.field, "extra");
  EXPECT_EQ(e.op, "heartbeat");
  EXPECT_EQ(*e.id, 1);
  e = bad(
      R"({"type":"set_gripper_target","id":7,"arm":"left","position":{"x":0.6,"y":0.2,"z":0.9,"w":1},)"
      R"("orientation":{"w":1,"x":0,"y":0,"z":0}})");
  EXPECT_EQ(e.error.field, "position.w");
}

TEST(Protocol, WrongTypesAreNamed) {
  ProtocolError e = bad(R"({"type":"gripper","id":1,"arm":1,"action":"open"})");
  EXPECT_EQ(e.error.code, "wrong_type");
  EXPECT_EQ(e.error.field, "arm");
  e = bad(
      R"({"type":"set_gripper_target","id":7,"arm":"left","position":{"x":"0.6","y":0.2,"z":0.9},)"
      R"("orientation":{"w":1,"x":0,"y":0,"z":0}})");
  EXPECT_EQ(e.error.field, "position.x");
  EXPECT_EQ(e.error.code, "wrong_type");
  e = bad(R"({"type":"set_gripper_target","id":7,"arm":"left","position":[0.6,0.2,0.9],)"
          R"("orientation":{"w":1,"x":0,"y":0,"z":0}})");
  EXPECT_EQ(e.error.field, "position");
  EXPECT_EQ(bad(R"({"type":"instructions","id":1,"visible":"yes"})").error.field, "visible");
  EXPECT_EQ(bad(R"({"type":"head","id":1,"pan_steps":1.0,"tilt_steps":0})").error.code,
            "wrong_type");
  EXPECT_EQ(bad(R"({"type":"label","id":1,"text":null})").error.field, "text");
}

TEST(Protocol, NanAndInfinityAreRejected) {
  // JSON has no NaN literal: such a message is malformed
  EXPECT_EQ(
      bad(R"({"type":"set_gripper_target","id":7,"arm":"left","position":{"x":NaN,"y":0,"z":1},)"
          R"("orientation":{"w":1,"x":0,"y":0,"z":0}})")
          .error.code,
      "bad_json");
  // numbers beyond double range are malformed too (the parser refuses them)
  ProtocolError e = bad(
      R"({"type":"set_gripper_target","id":7,"arm":"left","position":{"x":0.5,"y":1e999,"z":1},)"
      R"("orientation":{"w":1,"x":0,"y":0,"z":0}})");
  EXPECT_EQ(e.error.code, "bad_json");
  EXPECT_EQ(e.error.field, "message");
  EXPECT_EQ(bad(R"({"type":"head","id":1,"pan_steps":Infinity,"tilt_steps":0})").error.code,
            "bad_json");
}

TEST(Protocol, OutOfRangeValuesNameFieldAndRange) {
  ProtocolError e = bad(R"({"type":"head","id":1,"pan_steps":6,"tilt_steps":0})");
  EXPECT_EQ(e.error.code, "out_of_range");
  EXPECT_EQ(e.error.field, "pan_steps");
  EXPECT_NE(e.error.message.find("-5..5"), std::string::npos);
  EXPECT_EQ(bad(R"({"type":"head","id":1,"pan_steps":0,"tilt_steps":-6})").error.field,
            "tilt_steps");
  EXPECT_EQ(bad(R"({"type":"select_camera","id":1,"camera":"head","fps":31})").error.field, "fps");
  EXPECT_EQ(bad(R"({"type":"select_camera","id":1,"camera":"head","fps":0})").error.field, "fps");
  e = bad(R"({"type":"select_camera","id":1,"camera":"head","quality":96})");
  EXPECT_EQ(e.error.field, "quality");
  EXPECT_NE(e.error.message.find("10..95"), std::string::npos);
  EXPECT_EQ(bad(R"({"type":"select_camera","id":1,"camera":"kinect"})").error.field, "camera");
  EXPECT_EQ(bad(R"({"type":"gripper","id":1,"arm":"middle","action":"open"})").error.field, "arm");
  EXPECT_EQ(bad(R"({"type":"gripper","id":1,"arm":"left","action":"squeeze"})").error.field,
            "action");
  EXPECT_EQ(
      bad(R"({"type":"set_gripper_target","id":7,"arm":"left","position":{"x":0.5,"y":0,"z":1},)"
          R"("orientation":{"w":0,"x":0,"y":0,"z":0}})")
          .error.field,
      "orientation");
  EXPECT_EQ(
      bad(R"({"type":"set_gripper_target","id":7,"arm":"left","position":{"x":0.5,"y":0,"z":1},)"
          R"("orientation":{"w":1,"x":0,"y":0,"z":0},"frame":"map"})")
          .error.field,
      "frame");
}

TEST(Protocol, LabelLimits) {
  EXPECT_EQ(bad(R"({"type":"label","id":1,"text":""})").error.field, "text");
  EXPECT_EQ(bad(R"({"type":"label","id":1,"text":"   "})").error.code, "out_of_range");
  EXPECT_EQ(bad(R"({"type":"label","id":1,"text":"a\nb"})").error.code, "out_of_range");
  EXPECT_EQ(bad(R"({"type":"label","id":1,"text":"a\u0007"})").error.code, "out_of_range");
  const std::string s64(64, 'a'), s65(65, 'a');
  good(R"({"type":"label","id":1,"text":")" + s64 + "\"}");
  EXPECT_EQ(bad(R"({"type":"label","id":1,"text":")" + s65 + "\"}").error.field, "text");
  // 64 characters of two bytes each are still 64 characters
  std::string wide;
  for (int i = 0; i < 64; ++i) wide += "é";
  good(R"({"type":"label","id":1,"text":")" + wide + "\"}");
}

TEST(Protocol, OversizeMessageIsRejectedBeforeParsing) {
  std::string big =
      R"({"type":"label","id":1,"text":")" + std::string(kMaxTextMessage, 'a') + "\"}";
  ProtocolError e = bad(big);
  EXPECT_EQ(e.error.code, "too_large");
  EXPECT_EQ(e.error.field, "message");
}

TEST(Protocol, RepliesAndEventsAreJson) {
  json a = json::parse(ack_message("gripper", 12, {{"arm", "left"}}));
  EXPECT_EQ(a["type"], "ack");
  EXPECT_EQ(a["op"], "gripper");
  EXPECT_EQ(a["id"], 12);
  EXPECT_EQ(a["arm"], "left");
  ProtocolError pe = bad(R"({"type":"head","id":4,"pan_steps":9,"tilt_steps":0})");
  json e = json::parse(error_message(pe));
  EXPECT_EQ(e["type"], "error");
  EXPECT_EQ(e["op"], "head");
  EXPECT_EQ(e["id"], 4);
  EXPECT_EQ(e["field"], "pan_steps");
  EXPECT_EQ(e["code"], "out_of_range");
  json n = json::parse(error_message(bad("{")));
  EXPECT_TRUE(n["id"].is_null());
  json ev = json::parse(event_message("score", 5, {{"score", 100}}));
  EXPECT_EQ(ev["type"], "score");
  EXPECT_EQ(ev["t_ms"], 5);
  EXPECT_EQ(ev["score"], 100);
}

TEST(Protocol, RateLimiterAllowsBurstThenRate) {
  RateLimiter r(60, 120);
  int passed = 0;
  for (int i = 0; i < 500; ++i) passed += r.allow(1000);
  EXPECT_EQ(passed, 120);
  EXPECT_FALSE(r.allow(1000));
  // one second later: 60 more
  passed = 0;
  for (int i = 0; i < 500; ++i) passed += r.allow(2000);
  EXPECT_EQ(passed, 60);
  // a quiet minute refills only up to the burst
  passed = 0;
  for (int i = 0; i < 500; ++i) passed += r.allow(62'000);
  EXPECT_EQ(passed, 120);
}

// ---- docs/protocol.md and the server agree -------------------------------
// The document is read from the source tree at test time.
std::string protocol_doc() {
  std::ifstream f(std::string(GRASPLAB_SOURCE_DIR) + "/docs/protocol.md");
  EXPECT_TRUE(f.good()) << "docs/protocol.md not found";
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The rows of the markdown table whose header line is exactly `header`:
// each row's first cell (its backticked word) and the whole row.
std::vector<std::pair<std::string, std::string>> doc_table(const std::string& doc,
                                                           const std::string& header) {
  std::vector<std::pair<std::string, std::string>> rows;
  std::istringstream in(doc);
  std::string line;
  bool found = false;
  while (std::getline(in, line))
    if (line == header) {
      found = true;
      break;
    }
  EXPECT_TRUE(found) << "no table '" << header << "' in docs/protocol.md";
  if (!found) return rows;
  std::getline(in, line);  // |---|---|
  while (std::getline(in, line) && line.rfind("| `", 0) == 0) {
    const std::size_t a = line.find('`'), b = line.find('`', a + 1);
    if (b == std::string::npos) break;
    rows.emplace_back(line.substr(a + 1, b - a - 1), line);
  }
  return rows;
}

std::set<std::string> first_cells(const std::vector<std::pair<std::string, std::string>>& t) {
  std::set<std::string> out;
  for (const auto& [k, row] : t) out.insert(k);
  return out;
}

TEST(ProtocolDocument, ListsExactlyTheErrorCodesTheServerSends) {
  const auto table = doc_table(protocol_doc(), "| code | when |");
  const std::set<std::string> documented = first_cells(table);
  const std::set<std::string> server(kErrorCodes.begin(), kErrorCodes.end());
  EXPECT_EQ(documented, server);
  // what the parser answers to bad input is among them
  for (const char* text :
       {"{", "[1]", R"({"type":"heartbeat","id":"x"})", R"({"type":"fly","id":1})",
        R"({"type":"heartbeat","id":1,"x":1})", R"({"type":"gripper","id":1,"arm":"left"})",
        R"({"type":"head","id":1,"pan_steps":9,"tilt_steps":0})"}) {
    const std::string code = bad(text).error.code;
    EXPECT_TRUE(documented.count(code)) << text << " -> " << code;
  }
  // a code the document does not list never reaches a client
  ProtocolError odd{"label", 3, make_error("not_found", "no such thing", "text")};
  EXPECT_EQ(json::parse(error_message(odd))["code"], "internal");
  // a gripper target outside the workspace: out_of_range, as §2 says (the
  // environment's reply is checked in live.Session.SpectatorsCannotCommand...)
  bool workspace_row = false;
  for (const auto& [code, row] : table)
    if (row.find("workspace") != std::string::npos) {
      EXPECT_EQ(code, "out_of_range") << row;
      workspace_row = true;
    }
  EXPECT_TRUE(workspace_row);
}

TEST(ProtocolDocument, ListsExactlyTheSessionEndReasonsTheServerSends) {
  const std::set<std::string> documented =
      first_cells(doc_table(protocol_doc(), "| reason | when |"));
  const std::set<std::string> server(kSessionEndReasons.begin(), kSessionEndReasons.end());
  EXPECT_EQ(documented, server);
  EXPECT_TRUE(documented.count("finished"));  // POST /api/me/finish (lab test checks the event)
  EXPECT_FALSE(documented.count("ended"));    // nothing sends it
}

}  // namespace
}  // namespace grasplab::live
