// JSON helpers of the API layer: the error body, and a strict reader of
// request bodies (unknown fields, wrong types and out-of-range values are
// errors naming the field). nlohmann::json stays in server/src.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <optional>
#include <set>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "grasplab/core/result.hpp"
#include "grasplab/server/http_types.hpp"

namespace grasplab::server {

using json = nlohmann::json;

// {"error":{"code":..,"message":..,"field":..}} with `status`.
HttpResponse error_reply(int status, const std::string& code, const std::string& message,
                         const std::string& field = {});
// An Error from storage or validation -> its HTTP status:
//   bad_request/wrong_type/unknown_field/malformed_json -> 400, unauthenticated -> 401,
//   forbidden/csrf/bad_origin -> 403, not_found -> 404, conflict -> 409,
//   too_large -> 413, unsupported_media_type -> 415, invalid_argument/out_of_range -> 422,
//   rate_limited -> 429, busy/io_error -> 503, anything else -> 500.
int status_for(const Error& e);

// In route handlers: return the error reply of a failed Result / Status.
#define TRY_ASSIGN(var, expr)                        \
  auto var##_r = (expr);                             \
  if (!var##_r) return error_reply(var##_r.error()); \
  auto var = std::move(var##_r.value())
#define TRY_STATUS(expr)                       \
  do {                                         \
    auto st_ = (expr);                         \
    if (!st_) return error_reply(st_.error()); \
  } while (0)

HttpResponse error_reply(const Error& e);
HttpResponse json_reply(int status, const json& body);

// A small self-contained HTML page (text/html, no scripts, no external
// resources) for people who navigated somewhere: a heading, what happened,
// and what to do. All text is HTML-escaped; `status` is the HTTP status.
HttpResponse html_message_page(int status, const std::string& title, const std::string& what,
                               const std::string& todo);
// True when the request is a browser's page navigation (GET/HEAD whose
// Accept header asks for text/html), as opposed to fetch()/API clients.
bool wants_html_page(const HttpRequest& req);
// The HTML page for a JSON error reply shown to a browser navigation
// (unknown page, link errors): the error's message, generic advice.
HttpResponse html_error_page(const HttpResponse& json_error);

// A parsed request body: must be a JSON object whose fields are all listed.
class JsonBody {
 public:
  // Errors: malformed_json (400), wrong_type (400, body not an object),
  // unknown_field (400, names the first unknown field). Empty body = {}.
  static Result<JsonBody> parse(const std::string& body,
                                std::initializer_list<const char*> allowed);

  bool has(const char* field) const;
  // Strings: UTF-8 validated by the JSON parser; length in bytes in [min, max].
  // Absent -> nullopt (or invalid_argument "required" when required).
  Result<std::optional<std::string>> string(const char* field, std::size_t min, std::size_t max,
                                            bool required = false) const;
  // Integers: JSON numbers without fraction in [min, max]; floats are wrong_type.
  Result<std::optional<std::int64_t>> integer(const char* field, std::int64_t min, std::int64_t max,
                                              bool required = false) const;
  Result<std::optional<bool>> boolean(const char* field, bool required = false) const;
  // `null` counts as present-and-null (returns true in *is_null).
  bool is_null(const char* field) const;
  const json& raw() const { return j_; }

 private:
  json j_;
};

// Parses a positive id ("17") of a path parameter; not_found otherwise
// (a malformed id cannot name an existing thing).
Result<std::int64_t> parse_id(const std::string& s, const std::string& field);
// Integer query parameter `name` in [min, max] (def when absent). Errors:
// bad_request (not an integer), out_of_range (the range named).
Result<std::int64_t> query_int(const HttpRequest& req, const char* name, std::int64_t def,
                               std::int64_t min, std::int64_t max);

}  // namespace grasplab::server
