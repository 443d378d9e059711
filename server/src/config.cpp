#include "grasplab/server/config.hpp"

#include <fstream>
#include <sstream>

#include "json_util.hpp"

namespace grasplab::server {

Status parse_listen(const std::string& s, HttpServerOptions& out) {
  const auto colon = s.rfind(':');
  if (colon == std::string::npos)
    return make_error("invalid_argument", "listen must be ADDRESS:PORT, e.g. 127.0.0.1:8080",
                      "listen");
  std::string host = s.substr(0, colon);
  const std::string port = s.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  if (host.empty()) host = "127.0.0.1";
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos)
    return make_error("invalid_argument", "port must be 0..65535", "listen");
  const long p = std::stol(port);
  if (p > 65535) return make_error("invalid_argument", "port must be 0..65535", "listen");
  out.address = host;
  out.port = static_cast<std::uint16_t>(p);
  return ok_status();
}

Status apply_config_json(const std::string& text, ServeConfig& cfg) {
  auto b = JsonBody::parse(text, {"listen",
                                  "web_root",
                                  "db",
                                  "io_threads",
                                  "handler_threads",
                                  "max_body_bytes",
                                  "max_upload_bytes",
                                  "max_header_bytes",
                                  "request_timeout_ms",
                                  "max_connections",
                                  "tls_cert",
                                  "tls_key",
                                  "allowed_origins",
                                  "kdf",
                                  "session_ttl_s",
                                  "reset_token_ttl_s",
                                  "registration_open",
                                  "secure_cookies",
                                  "db_connections",
                                  "db_sync",
                                  "login_max_failures_per_account",
                                  "login_max_failures_per_ip",
                                  "login_window_s",
                                  "trusted_proxies"});
  if (!b) return b.error();
  auto str = [&](const char* k, std::string& dst) -> Status {
    auto v = b->string(k, 0, 4096);
    if (!v) return v.error();
    if (*v) dst = **v;
    return ok_status();
  };
  auto integer = [&](const char* k, std::int64_t lo, std::int64_t hi, auto& dst) -> Status {
    auto v = b->integer(k, lo, hi);
    if (!v) return v.error();
    if (*v) dst = static_cast<std::remove_reference_t<decltype(dst)>>(**v);
    return ok_status();
  };
  auto boolean = [&](const char* k, bool& dst) -> Status {
    auto v = b->boolean(k);
    if (!v) return v.error();
    if (*v) dst = **v;
    return ok_status();
  };
  std::string listen, kdf, sync;
  std::int64_t window_s = cfg.app.login_per_account.window_ms / 1000;
  for (Status st :
       {str("listen", listen),
        str("web_root", cfg.app.web_root),
        str("db", cfg.app.db_path),
        str("tls_cert", cfg.http.tls_cert_file),
        str("tls_key", cfg.http.tls_key_file),
        str("kdf", kdf),
        str("db_sync", sync),
        integer("io_threads", 1, 64, cfg.http.io_threads),
        integer("handler_threads", 1, 256, cfg.http.handler_threads),
        integer("max_body_bytes", 1024, 1LL << 30, cfg.http.max_body_bytes),
        integer("max_upload_bytes", 1024, 1LL << 30, cfg.http.max_upload_bytes),
        integer("max_header_bytes", 512, 1 << 20, cfg.http.max_header_bytes),
        integer("request_timeout_ms", 100, 600'000, cfg.http.request_timeout_ms),
        integer("max_connections", 1, 100'000, cfg.http.max_connections),
        integer("session_ttl_s", 60, 30LL * 24 * 3600, cfg.app.session_ttl_s),
        integer("reset_token_ttl_s", 60, 7LL * 24 * 3600, cfg.app.reset_token_ttl_s),
        integer("db_connections", 1, 64, cfg.app.db_connections),
        integer("login_max_failures_per_account", 1, 1000, cfg.app.login_per_account.max_events),
        integer("login_max_failures_per_ip", 1, 100000, cfg.app.login_per_ip.max_events),
        integer("login_window_s", 1, 24 * 3600, window_s),
        boolean("registration_open", cfg.app.registration_open),
        boolean("secure_cookies", cfg.app.secure_cookies)}) {
    if (!st) return st;
  }
  cfg.app.login_per_account.window_ms = window_s * 1000;
  cfg.app.login_per_ip.window_ms = window_s * 1000;
  if (!listen.empty()) {
    if (auto st = parse_listen(listen, cfg.http); !st) return st;
  }
  if (!kdf.empty()) {
    auto k = parse_kdf_strength(kdf);
    if (!k) return k.error();
    cfg.app.kdf = *k;
  }
  if (!sync.empty()) {
    if (sync != "full" && sync != "normal")
      return make_error("invalid_argument", "db_sync must be full or normal", "db_sync");
    cfg.app.db_sync_full = sync == "full";
  }
  if (b->has("trusted_proxies")) {
    const auto& a = b->raw().at("trusted_proxies");
    if (!a.is_array() || a.size() > 256)
      return make_error("wrong_type", "trusted_proxies must be an array of at most 256 strings",
                        "trusted_proxies");
    cfg.http.trusted_proxies.clear();
    for (const auto& o : a) {
      if (!o.is_string())
        return make_error("wrong_type", "trusted_proxies must hold strings", "trusted_proxies");
      auto r = parse_ip_range(o.get<std::string>());
      if (!r) return make_error(r.error().code, r.error().message, "trusted_proxies");
      cfg.http.trusted_proxies.push_back(*r);
    }
  }
  if (b->has("allowed_origins")) {
    const auto& a = b->raw().at("allowed_origins");
    if (!a.is_array())
      return make_error("wrong_type", "allowed_origins must be an array", "allowed_origins");
    cfg.app.allowed_origins.clear();
    for (const auto& o : a) {
      if (!o.is_string() || o.get<std::string>().size() > 512)
        return make_error("wrong_type", "allowed_origins must hold strings", "allowed_origins");
      cfg.app.allowed_origins.push_back(o.get<std::string>());
    }
  }
  return ok_status();
}

Status load_config_file(const std::string& path, ServeConfig& cfg) {
  std::ifstream in(path);
  if (!in) return make_error("io_error", "cannot read config file '" + path + "'", "config");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (ss.str().size() > (1u << 20))
    return make_error("too_large", "config file is larger than 1 MiB", "config");
  auto st = apply_config_json(ss.str(), cfg);
  if (!st) {
    Error e = st.error();
    e.message = path + ": " + e.message;
    return e;
  }
  return ok_status();
}

}  // namespace grasplab::server
