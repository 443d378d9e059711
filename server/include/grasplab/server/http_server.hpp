// HttpServer: the network layer. Boost.Beast HTTP/1.1 (optionally TLS via
// OpenSSL) on one io_context run by `io_threads` threads, one strand per
// connection. Request handling runs on a separate pool of `handler_threads`
// so that database access and password hashing never block the I/O threads.
//
// Threading model:
//   - I/O threads: accept, TLS handshake, read/parse, write. A connection's
//     state is only touched on its strand.
//   - handler threads: call the HttpHandler (sync), then post the response
//     back to the connection's strand.
//   - start()/stop() from any one controlling thread.
//
// Limits (all bounded): header bytes and body bytes per request (a request
// over a limit gets 413 with a JSON error and the connection is closed), the
// time to receive one request and to send one response, and the number of
// open connections (over it, new connections are closed at once and counted).
//
// WebSocket: a request with `Upgrade: websocket` to a path registered with
// set_websocket_endpoint() is decided by that endpoint on a handler thread
// (websocket.hpp); other upgrade requests are answered 404. An open
// WebSocket has its own limits: the largest message read (over it: close
// 1009), the text waiting to be written (over it, i.e. the client stopped
// reading: close 1008), the time one message may take to write, and an
// idle timeout with pings.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/server/forwarded.hpp"
#include "grasplab/server/http_types.hpp"
#include "grasplab/server/metrics.hpp"
#include "grasplab/server/websocket.hpp"

namespace grasplab::server {

struct HttpServerOptions {
  std::string address = "127.0.0.1";         // IPv4/IPv6 literal to bind
  std::uint16_t port = 0;                    // 0 = ephemeral; the bound port is returned by start()
  int io_threads = 2;                        // [1, 64]
  int handler_threads = 2;                   // [1, 256]
  std::size_t max_header_bytes = 16 * 1024;  // request line + headers
  std::size_t max_body_bytes = 1024 * 1024;  // request body
  // Upload routes: a POST to one of these exact paths may carry up to
  // max_upload_bytes [max_body_bytes, 1 GiB] and has upload_timeout_ms to
  // arrive (App::upload_paths(): the object library's archive upload).
  std::vector<std::string> upload_paths;
  std::size_t max_upload_bytes = 80ull << 20;
  int upload_timeout_ms = 300'000;
  int request_timeout_ms = 15'000;  // to receive one whole request (also keep-alive idle)
  int write_timeout_ms = 30'000;    // to send one response
  std::size_t max_connections = 512;
  // Built-in TLS: both set = every connection is TLS (TLS 1.2+). PEM files.
  std::string tls_cert_file;
  std::string tls_key_file;
  // WebSocket limits (see above).
  std::size_t ws_max_message_bytes = 64 * 1024;         // [1 KiB, 16 MiB]
  std::size_t ws_max_text_backlog_bytes = 1024 * 1024;  // queued text per connection
  int ws_write_timeout_ms = 20'000;                     // one message
  int ws_idle_timeout_ms = 60'000;                      // nothing from the client (pings at half)
  // Reverse proxies whose X-Forwarded-For / X-Forwarded-Proto are believed
  // (forwarded.hpp); empty = those headers are ignored from everyone.
  std::vector<IpRange> trusted_proxies;
  // One line per request (remote, method, target, status, bytes, ms). Null = stderr.
  std::function<void(const std::string&)> log;
};

// Called on a handler thread for every complete request. Must not throw
// (exceptions are caught and answered 500 as a last resort).
using HttpHandler = std::function<HttpResponse(const HttpRequest&)>;

class HttpServer {
 public:
  // `metrics` may be null; when set the server maintains
  // grasplab_http_connections_active, grasplab_http_connections_rejected_total
  // and grasplab_http_protocol_errors_total{kind=...}.
  HttpServer(HttpServerOptions options, HttpHandler handler, Metrics* metrics = nullptr);
  ~HttpServer();  // stops
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds, listens and starts the threads. Returns the bound port. Errors:
  // invalid_argument (address, options), io_error (bind/listen), tls_error
  // (certificate or key unreadable or not matching).
  Result<std::uint16_t> start();
  // Routes WebSocket upgrades of `path` (exact match, e.g. "/ws") to the
  // endpoint. Call before start().
  void set_websocket_endpoint(std::string path, WsEndpoint endpoint);

  // Stops accepting, closes connections, joins all threads. Idempotent.
  void stop();

  std::uint16_t port() const;
  bool tls() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace grasplab::server
