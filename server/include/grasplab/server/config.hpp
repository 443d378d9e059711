// Configuration of `grasplab serve`: a JSON file (strict: unknown keys are
// errors) and command-line flags, flags winning. Secrets are not part of the
// configuration (passwords come from stdin; TLS keys are file paths).
#pragma once

#include <string>

#include "grasplab/core/result.hpp"
#include "grasplab/server/app.hpp"
#include "grasplab/server/http_server.hpp"

namespace grasplab::server {

struct ServeConfig {
  HttpServerOptions http;
  AppConfig app;
  bool live = true;        // run the environments and the /ws endpoint
  double sim_speed = 1.0;  // simulated seconds per wall second, 0.1 .. 50
  // Stream adaptation of participants' camera feeds (docs/protocol.md
  // "Stream adaptation"): limits the adaptation stays within.
  bool stream_adapt = true;
  int stream_min_fps = 10, stream_max_fps = 30;          // 1..30
  int stream_min_quality = 20, stream_max_quality = 75;  // 10..95
};

// "127.0.0.1:8080", "[::1]:8080", ":8080" (= 127.0.0.1), port 0..65535.
Status parse_listen(const std::string& s, HttpServerOptions& out);

// Applies the keys of a JSON config document onto `cfg`. Keys:
//   listen, web_root, db, io_threads, handler_threads, max_body_bytes, max_upload_bytes,
//   max_header_bytes, request_timeout_ms, max_connections, tls_cert, tls_key,
//   allowed_origins (array), kdf, session_ttl_s, reset_token_ttl_s,
//   registration_open, secure_cookies, db_connections, db_sync
//   ("full"|"normal"), login_max_failures_per_account, login_max_failures_per_ip,
//   login_window_s, trusted_proxies (array of addresses / CIDR ranges).
Status apply_config_json(const std::string& text, ServeConfig& cfg);
Status load_config_file(const std::string& path, ServeConfig& cfg);

}  // namespace grasplab::server
