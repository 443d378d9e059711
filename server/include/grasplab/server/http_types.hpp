// Plain HTTP request/response values exchanged between the network layer
// (HttpServer, Beast inside) and the application (App, router, handlers).
// No Beast types here: handlers are testable and cheap to compile.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace grasplab::server {

struct HttpRequest {
  std::string method;  // upper case: "GET", "POST", "HEAD" ...
  std::string target;  // as received: "/api/studies?limit=10"
  std::string path;    // percent-decoded path without the query: "/api/studies"
  std::string query;   // raw query string without '?', may be empty
  // Header names are lower case; repeated headers keep their order.
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  // The client's IP as text ("127.0.0.1"): the TCP peer, or behind a trusted
  // proxy the address it vouches for (forwarded.hpp). Rate limits key on it.
  std::string remote_address;
  std::string peer_address;  // the TCP peer itself (a proxy's address when behind one)
  // The client reached us over TLS: built-in TLS, or a trusted proxy's
  // X-Forwarded-Proto https (cookies are then marked Secure).
  bool tls = false;

  // First value of a header (name is case-insensitive), empty if absent.
  std::string header(std::string_view name) const;
  bool has_header(std::string_view name) const;
  // Value of cookie `name` from the Cookie header(s), nullopt if absent.
  std::optional<std::string> cookie(std::string_view name) const;
  // Percent-decoded value of query parameter `name`, nullopt if absent.
  std::optional<std::string> query_param(std::string_view name) const;
};

struct HttpResponse {
  int status = 200;
  std::vector<std::pair<std::string, std::string>> headers;  // e.g. {"Set-Cookie", "..."}
  std::string content_type = "application/json";
  std::string body;
  // What the request log shows as the target instead of the raw one, when the
  // raw target holds a secret (e.g. "/p/{token}"). Empty = log the path.
  std::string log_target;

  void set_header(std::string name, std::string value);
  std::string header(std::string_view name) const;
};

// Percent-decodes `s` ('+' is kept unless `plus_as_space`). Returns nullopt on
// a malformed escape or an encoded NUL byte.
std::optional<std::string> percent_decode(std::string_view s, bool plus_as_space = false);

// Case-insensitive ASCII comparison.
bool iequals(std::string_view a, std::string_view b);

// Reason phrase for a status code ("Not Found").
std::string_view status_reason(int status);

}  // namespace grasplab::server
