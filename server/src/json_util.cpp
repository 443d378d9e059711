#include "json_util.hpp"

#include <cctype>
#include <charconv>
#include <string_view>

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

namespace {

std::string html_escape(std::string_view in) {
  std::string out;
  out.reserve(in.size() + 16);
  for (char c : in) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace

HttpResponse html_message_page(int status, const std::string& title, const std::string& what,
                               const std::string& todo) {
  HttpResponse r;
  r.status = status;
  r.content_type = "text/html; charset=utf-8";
  r.body =
      "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
      "<link rel=\"icon\" href=\"/favicon.svg\" type=\"image/svg+xml\">"
      "<title>" +
      html_escape(title) +
      " - grasplab</title><style>body{font:17px/1.5 system-ui,sans-serif;margin:0;"
      "background:#f4f5f7;color:#1d2330}main{max-width:36em;margin:12vh auto;padding:2em;"
      "background:#fff;border-radius:8px;box-shadow:0 1px 4px #0002}h1{font-size:1.4em;"
      "margin-top:0}</style></head><body><main class=\"message-page\" data-status=\"" +
      std::to_string(status) + "\"><h1>" + html_escape(title) + "</h1><p id=\"what\">" +
      html_escape(what) + "</p><p id=\"todo\">" + html_escape(todo) + "</p></main></body></html>\n";
  r.set_header("Cache-Control", "no-store");
  return r;
}

bool wants_html_page(const HttpRequest& req) {
  if (req.method != "GET" && req.method != "HEAD") return false;
  return req.header("accept").find("text/html") != std::string::npos;
}

HttpResponse html_error_page(const HttpResponse& json_error) {
  std::string message = "Something went wrong.";
  auto j = json::parse(json_error.body, nullptr, false);
  if (j.is_object() && j.contains("error") && j["error"].is_object() &&
      j["error"].contains("message") && j["error"]["message"].is_string())
    message = j["error"]["message"].get<std::string>();
  if (message.empty()) message = "Something went wrong.";
  message[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(message[0])));
  if (message.back() != '.') message += '.';
  const int s = json_error.status;
  const std::string title = s == 404               ? "Page not found"
                            : s == 409             ? "This cannot be done now"
                            : s == 401 || s == 403 ? "Not allowed"
                            : s == 429             ? "Too many requests"
                            : s >= 500             ? "The lab has a problem"
                                                   : "This request cannot be handled";
  const std::string todo = s >= 500 || s == 429
                               ? "Please wait a minute and reload the page. If it keeps happening, "
                                 "contact the researcher who sent you the link."
                               : "Check that you opened the whole link you were given. If you need "
                                 "help, contact the researcher who sent it to you.";
  HttpResponse r = html_message_page(s, title, message, todo);
  for (const auto& [k, v] : json_error.headers)
    if (k == "Allow" || k == "Retry-After") r.set_header(k, v);
  return r;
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
