#include "grasplab/live/protocol.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>

namespace grasplab::live {
namespace {

using nlohmann::json;

Error err(std::string code, std::string message, std::string field) {
  return make_error(std::move(code), std::move(message), std::move(field));
}

// every key of obj must be one of `allowed`
Status only_fields(const json& obj, std::initializer_list<std::string_view> allowed,
                   std::string_view prefix) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = false;
    for (std::string_view a : allowed) known = known || it.key() == a;
    if (!known) {
      std::string f = std::string(prefix) + it.key();
      if (f.size() > 64) f = f.substr(0, 64);
      return err("unknown_field", "unknown field \"" + f + "\"", f);
    }
  }
  return ok_status();
}

const json* member(const json& obj, std::string_view key) {
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

Result<const json*> required(const json& obj, std::string_view key, const std::string& field) {
  const json* v = member(obj, key);
  if (!v) return err("missing_field", "field " + field + " is required", field);
  return v;
}

Result<std::int64_t> get_int(const json& obj, std::string_view key, std::int64_t lo,
                             std::int64_t hi, const std::string& field) {
  Result<const json*> v = required(obj, key, field);
  if (!v) return v.error();
  const json& j = **v;
  const std::string range = std::to_string(lo) + ".." + std::to_string(hi);
  if (!j.is_number_integer())
    return err("wrong_type", field + " must be an integer in " + range, field);
  if (j.is_number_unsigned()) {
    const std::uint64_t u = j.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi) || static_cast<std::int64_t>(u) < lo)
      return err("out_of_range", field + " must be in " + range, field);
    return static_cast<std::int64_t>(u);
  }
  const std::int64_t x = j.get<std::int64_t>();
  if (x < lo || x > hi) return err("out_of_range", field + " must be in " + range, field);
  return x;
}

Result<double> get_number(const json& obj, std::string_view key, const std::string& field) {
  Result<const json*> v = required(obj, key, field);
  if (!v) return v.error();
  const json& j = **v;
  if (!j.is_number()) return err("wrong_type", field + " must be a number", field);
  const double x = j.get<double>();
  if (!std::isfinite(x)) return err("not_finite", field + " must be a finite number", field);
  return x;
}

Result<std::string> get_string(const json& obj, std::string_view key, const std::string& field) {
  Result<const json*> v = required(obj, key, field);
  if (!v) return v.error();
  if (!(*v)->is_string()) return err("wrong_type", field + " must be a string", field);
  return (*v)->get<std::string>();
}

Result<bool> get_bool(const json& obj, std::string_view key, const std::string& field) {
  Result<const json*> v = required(obj, key, field);
  if (!v) return v.error();
  if (!(*v)->is_boolean()) return err("wrong_type", field + " must be true or false", field);
  return (*v)->get<bool>();
}

Result<const json*> get_object(const json& obj, std::string_view key, const std::string& field) {
  Result<const json*> v = required(obj, key, field);
  if (!v) return v.error();
  if (!(*v)->is_object()) return err("wrong_type", field + " must be an object", field);
  return v;
}

Result<sim::Arm> get_arm(const json& obj) {
  Result<std::string> s = get_string(obj, "arm", "arm");
  if (!s) return s.error();
  if (*s == "left") return sim::Arm::kLeft;
  if (*s == "right") return sim::Arm::kRight;
  return err("out_of_range", "arm must be \"left\" or \"right\"", "arm");
}

#define GL_TRY(var, expr) \
  auto var = (expr);      \
  if (!var) return var.error()

Status parse_pose(const json& j, Command& c) {
  GL_TRY(pos, get_object(j, "position", "position"));
  if (Status s = only_fields(**pos, {"x", "y", "z"}, "position."); !s) return s;
  GL_TRY(x, get_number(**pos, "x", "position.x"));
  GL_TRY(y, get_number(**pos, "y", "position.y"));
  GL_TRY(z, get_number(**pos, "z", "position.z"));
  GL_TRY(ori, get_object(j, "orientation", "orientation"));
  if (Status s = only_fields(**ori, {"w", "x", "y", "z"}, "orientation."); !s) return s;
  GL_TRY(qw, get_number(**ori, "w", "orientation.w"));
  GL_TRY(qx, get_number(**ori, "x", "orientation.x"));
  GL_TRY(qy, get_number(**ori, "y", "orientation.y"));
  GL_TRY(qz, get_number(**ori, "z", "orientation.z"));
  const double n = std::sqrt(*qw * *qw + *qx * *qx + *qy * *qy + *qz * *qz);
  if (!(n > 1e-6) || !std::isfinite(n))
    return err("out_of_range", "orientation must be a non-zero quaternion {w,x,y,z}",
               "orientation");
  std::string frame = "base_link";
  if (member(j, "frame")) {
    GL_TRY(f, get_string(j, "frame", "frame"));
    frame = *f;
  }
  if (frame != "base_link") return err("out_of_range", "frame must be \"base_link\"", "frame");
  c.target.position = {*x, *y, *z};
  c.target.orientation = {*qw / n, *qx / n, *qy / n, *qz / n};
  c.target.frame = frame;
  return ok_status();
}

Status parse_body(const json& j, Command& c) {
  switch (c.type) {
    case CommandType::kSetGripperTarget: {
      if (Status s = only_fields(j, {"type", "id", "arm", "position", "orientation", "frame"}, "");
          !s)
        return s;
      GL_TRY(arm, get_arm(j));
      c.arm = *arm;
      return parse_pose(j, c);
    }
    case CommandType::kGripper: {
      if (Status s = only_fields(j, {"type", "id", "arm", "action"}, ""); !s) return s;
      GL_TRY(arm, get_arm(j));
      c.arm = *arm;
      GL_TRY(action, get_string(j, "action", "action"));
      if (*action != "open" && *action != "close")
        return err("out_of_range", "action must be \"open\" or \"close\"", "action");
      c.close = *action == "close";
      return ok_status();
    }
    case CommandType::kHead: {
      if (Status s = only_fields(j, {"type", "id", "pan_steps", "tilt_steps"}, ""); !s) return s;
      GL_TRY(pan, get_int(j, "pan_steps", -kMaxHeadSteps, kMaxHeadSteps, "pan_steps"));
      GL_TRY(tilt, get_int(j, "tilt_steps", -kMaxHeadSteps, kMaxHeadSteps, "tilt_steps"));
      c.pan_steps = static_cast<int>(*pan);
      c.tilt_steps = static_cast<int>(*tilt);
      return ok_status();
    }
    case CommandType::kSelectCamera: {
      if (Status s = only_fields(j, {"type", "id", "camera", "fps", "quality"}, ""); !s) return s;
      GL_TRY(cam, get_string(j, "camera", "camera"));
      Result<sim::CameraId> id = sim::camera_from_string(*cam);
      if (!id)
        return err("out_of_range", "camera must be \"head\", \"left_forearm\" or \"right_forearm\"",
                   "camera");
      c.camera = *id;
      if (member(j, "fps")) {
        GL_TRY(fps, get_int(j, "fps", kMinFps, kMaxFps, "fps"));
        c.fps = static_cast<int>(*fps);
      }
      if (member(j, "quality")) {
        GL_TRY(q, get_int(j, "quality", kMinQuality, kMaxQuality, "quality"));
        c.quality = static_cast<int>(*q);
      }
      return ok_status();
    }
    case CommandType::kLabel: {
      if (Status s = only_fields(j, {"type", "id", "text"}, ""); !s) return s;
      GL_TRY(text, get_string(j, "text", "text"));
      std::size_t chars = 0;
      bool visible = false;
      for (unsigned char ch : *text) {
        if (ch < 0x20 || ch == 0x7f)
          return err("out_of_range", "text must be printable (no control characters)", "text");
        if ((ch & 0xC0) != 0x80) ++chars;
        visible = visible || (ch != ' ');
      }
      if (chars < 1 || chars > kMaxLabelChars || !visible)
        return err("out_of_range", "text must be 1..64 printable characters, not only spaces",
                   "text");
      c.text = *text;
      return ok_status();
    }
    case CommandType::kInstructions: {
      if (Status s = only_fields(j, {"type", "id", "visible"}, ""); !s) return s;
      GL_TRY(v, get_bool(j, "visible", "visible"));
      c.visible = *v;
      return ok_status();
    }
    case CommandType::kHeartbeat:
      return only_fields(j, {"type", "id"}, "");
    case CommandType::kFrameAck: {
      // kind "camera" (default) names the camera; kind "clouds" (an
      // object-cloud frame) names none
      if (Status s = only_fields(j, {"type", "id", "kind", "camera", "seq"}, ""); !s) return s;
      if (j.contains("kind")) {
        GL_TRY(kind, get_string(j, "kind", "kind"));
        if (*kind == "clouds")
          c.clouds = true;
        else if (*kind != "camera")
          return err("out_of_range", "kind must be \"camera\" or \"clouds\"", "kind");
      }
      if (c.clouds) {
        if (j.contains("camera"))
          return err("unknown_field", "a frame_ack of kind \"clouds\" names no camera", "camera");
      } else {
        GL_TRY(cam, get_string(j, "camera", "camera"));
        Result<sim::CameraId> id = sim::camera_from_string(*cam);
        if (!id)
          return err("out_of_range",
                     "camera must be \"head\", \"left_forearm\" or \"right_forearm\"", "camera");
        c.camera = *id;
      }
      GL_TRY(seq, get_int(j, "seq", 1, 4'294'967'295LL, "seq"));
      c.seq = static_cast<std::uint32_t>(*seq);
      return ok_status();
    }
  }
  return ok_status();
}

Result<CommandType> command_type(std::string_view s) {
  for (CommandType t : {CommandType::kSetGripperTarget, CommandType::kGripper, CommandType::kHead,
                        CommandType::kSelectCamera, CommandType::kLabel, CommandType::kInstructions,
                        CommandType::kHeartbeat, CommandType::kFrameAck})
    if (to_string(t) == s) return t;
  return err("unknown_type",
             "type must be one of set_gripper_target, gripper, head, select_camera, label, "
             "instructions, heartbeat, frame_ack",
             "type");
}

}  // namespace

std::string_view to_string(CommandType t) {
  switch (t) {
    case CommandType::kSetGripperTarget:
      return "set_gripper_target";
    case CommandType::kGripper:
      return "gripper";
    case CommandType::kHead:
      return "head";
    case CommandType::kSelectCamera:
      return "select_camera";
    case CommandType::kLabel:
      return "label";
    case CommandType::kInstructions:
      return "instructions";
    case CommandType::kHeartbeat:
      return "heartbeat";
    case CommandType::kFrameAck:
      return "frame_ack";
  }
  return "unknown";
}

ParsedCommand parse_command(std::string_view text) {
  ParsedCommand out;
  if (text.size() > kMaxTextMessage) {
    out.error.error = err("too_large",
                          "message is " + std::to_string(text.size()) + " bytes, at most " +
                              std::to_string(kMaxTextMessage) + " allowed",
                          "message");
    return out;
  }
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    out.error.error =
        err("bad_json", "message is not valid JSON (UTF-8, no NaN/Infinity)", "message");
    return out;
  }
  if (!j.is_object()) {
    out.error.error = err("wrong_type", "message must be a JSON object", "message");
    return out;
  }
  // the id first, so every later error can name it
  if (const json* id = member(j, "id")) {
    if (id->is_number_integer()) {
      Result<std::int64_t> v = get_int(j, "id", 0, kMaxRequestId, "id");
      if (v) out.error.id = *v;
    }
  }
  Result<std::string> type = get_string(j, "type", "type");
  if (!type) {
    out.error.error = type.error();
    return out;
  }
  Result<CommandType> t = command_type(*type);
  if (!t) {
    out.error.error = t.error();
    return out;
  }
  out.error.op = *type;
  Result<std::int64_t> id = get_int(j, "id", 0, kMaxRequestId, "id");
  if (!id) {
    out.error.error = id.error();
    return out;
  }
  Command c;
  c.type = *t;
  c.id = *id;
  if (Status s = parse_body(j, c); !s) {
    out.error.error = s.error();
    return out;
  }
  out.command = std::move(c);
  return out;
}

std::string ack_message(std::string_view op, std::int64_t id, const nlohmann::json& extra) {
  json j = extra.is_object() ? extra : json::object();
  j["type"] = "ack";
  j["op"] = op;
  j["id"] = id;
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

bool is_error_code(std::string_view code) {
  return std::find(kErrorCodes.begin(), kErrorCodes.end(), code) != kErrorCodes.end();
}

bool is_session_end_reason(std::string_view reason) {
  return std::find(kSessionEndReasons.begin(), kSessionEndReasons.end(), reason) !=
         kSessionEndReasons.end();
}

std::string error_message(const ProtocolError& e) {
  json j;
  j["type"] = "error";
  j["op"] = e.op;
  j["id"] = e.id ? json(*e.id) : json(nullptr);
  // only documented codes go out (an unexpected one is a server fault)
  j["code"] = is_error_code(e.error.code) ? e.error.code : std::string("internal");
  j["message"] = e.error.message;
  j["field"] = e.error.field;
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string event_message(std::string_view type, std::int64_t t_ms, const nlohmann::json& body) {
  json j = body.is_object() ? body : json::object();
  j["type"] = type;
  j["t_ms"] = t_ms;
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

ProtocolError command_error(const Command& c, Error e) {
  return ProtocolError{std::string(to_string(c.type)), c.id, std::move(e)};
}

RateLimiter::RateLimiter(double rate, double burst) : rate_(rate), burst_(burst), tokens_(burst) {}

bool RateLimiter::allow(std::int64_t now_ms) {
  if (last_ms_ >= 0 && now_ms > last_ms_)
    tokens_ = std::min(burst_, tokens_ + rate_ * static_cast<double>(now_ms - last_ms_) / 1000.0);
  if (last_ms_ < 0 || now_ms > last_ms_) last_ms_ = now_ms;
  if (tokens_ < 1.0) return false;
  tokens_ -= 1.0;
  return true;
}

}  // namespace grasplab::live
