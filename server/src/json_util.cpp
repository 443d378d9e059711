#include "json_util.hpp"

#include <charconv>

namespace grasplab::server {

HttpResponse error_reply(int status, const std::string& code, const std::string& message,
                         const std::string& field) {
  HttpResponse r;
  r.status = status;
  json j = {{"error", {{"code", code}, {"message", message}, {"field", field}}}};
  r.body = j.dump(-1, ' ', false, json::error_handler_t::replace);
  r.set_header("Cache-Control", "no-store");
  return r;
}

int status_for(const Error& e) {
  const std::string& c = e.code;
  if (c == "bad_request" || c == "wrong_type" || c == "unknown_field" || c == "malformed_json" ||
      c == "missing_field")
    return 400;
  if (c == "unauthenticated") return 401;
  if (c == "forbidden" || c == "csrf" || c == "bad_origin" || c == "outside_slot") return 403;
  if (c == "not_found") return 404;
  if (c == "conflict") return 409;
  if (c == "too_large") return 413;
  if (c == "unsupported_media_type") return 415;
  if (c == "invalid_argument" || c == "out_of_range") return 422;
  if (c == "rate_limited") return 429;
  if (c == "busy" || c == "io_error" || c == "unavailable") return 503;
  return 500;
}

HttpResponse error_reply(const Error& e) {
  const int status = status_for(e);
  // never leak internals of a 500
  if (status == 500) return error_reply(500, "internal", "internal error", {});
  return error_reply(status, e.code, e.message, e.field);
}

HttpResponse json_reply(int status, const json& body) {
  HttpResponse r;
  r.status = status;
  r.body = body.dump(-1, ' ', false, json::error_handler_t::replace);
  r.set_header("Cache-Control", "no-store");
  return r;
}

Result<JsonBody> JsonBody::parse(const std::string& body,
                                 std::initializer_list<const char*> allowed) {
  JsonBody b;
  if (body.empty()) {
    b.j_ = json::object();
    return b;
  }
  b.j_ = json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (b.j_.is_discarded()) return make_error("malformed_json", "request body is not valid JSON");
  if (!b.j_.is_object())
    return make_error("wrong_type", "request body must be a JSON object", "body");
  for (const auto& [k, v] : b.j_.items()) {
    bool known = false;
    for (const char* a : allowed)
      if (k == a) known = true;
    if (!known)
      return make_error("unknown_field", "unknown field '" + k.substr(0, 64) + "'",
                        k.substr(0, 64));
  }
  return b;
}

bool JsonBody::has(const char* field) const {
  return j_.contains(field);
}

bool JsonBody::is_null(const char* field) const {
  return j_.contains(field) && j_.at(field).is_null();
}

Result<std::optional<std::string>> JsonBody::string(const char* field, std::size_t min,
                                                    std::size_t max, bool required) const {
  if (!j_.contains(field) || j_.at(field).is_null()) {
    if (required) return make_error("missing_field", std::string(field) + " is required", field);
    return std::optional<std::string>{};
  }
  const auto& v = j_.at(field);
  if (!v.is_string())
    return make_error("wrong_type", std::string(field) + " must be a string", field);
  const auto& s = v.get_ref<const std::string&>();
  if (s.size() < min || s.size() > max)
    return make_error("out_of_range",
                      std::string(field) + " must be " + std::to_string(min) + ".." +
                          std::to_string(max) + " bytes long",
                      field);
  return std::optional<std::string>{s};
}

Result<std::optional<std::int64_t>> JsonBody::integer(const char* field, std::int64_t min,
                                                      std::int64_t max, bool required) const {
  if (!j_.contains(field) || j_.at(field).is_null()) {
    if (required) return make_error("missing_field", std::string(field) + " is required", field);
    return std::optional<std::int64_t>{};
  }
  const auto& v = j_.at(field);
  std::int64_t x = 0;
  if (v.is_number_integer()) {
    if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX))
      return make_error("out_of_range", std::string(field) + " is too large", field);
    x = v.get<std::int64_t>();
  } else {
    return make_error("wrong_type", std::string(field) + " must be an integer", field);
  }
  if (x < min || x > max)
    return make_error("out_of_range",
                      std::string(field) + " must be in [" + std::to_string(min) + ", " +
                          std::to_string(max) + "]",
                      field);
  return std::optional<std::int64_t>{x};
}

Result<std::optional<bool>> JsonBody::boolean(const char* field, bool required) const {
  if (!j_.contains(field) || j_.at(field).is_null()) {
    if (required) return make_error("missing_field", std::string(field) + " is required", field);
    return std::optional<bool>{};
  }
  const auto& v = j_.at(field);
  if (!v.is_boolean())
    return make_error("wrong_type", std::string(field) + " must be a boolean", field);
  return std::optional<bool>{v.get<bool>()};
}

Result<std::int64_t> parse_id(const std::string& s, const std::string& field) {
  std::int64_t v = 0;
  const auto* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, v);
  if (s.empty() || ec != std::errc() || p != end || v <= 0)
    return make_error("not_found", field + " '" + s.substr(0, 32) + "' does not exist", field);
  return v;
}

Result<std::int64_t> query_int(const HttpRequest& req, const char* name, std::int64_t def,
                               std::int64_t min, std::int64_t max) {
  auto v = req.query_param(name);
  if (!v) return def;
  std::int64_t x = 0;
  try {
    std::size_t pos = 0;
    x = std::stoll(*v, &pos);
    if (pos != v->size()) throw std::invalid_argument("trailing");
  } catch (...) {
    return make_error("bad_request", std::string(name) + " must be an integer", name);
  }
  if (x < min || x > max)
    return make_error("out_of_range",
                      std::string(name) + " must be in [" + std::to_string(min) + ", " +
                          std::to_string(max) + "]",
                      name);
  return x;
}

}  // namespace grasplab::server
