// Internals of the HTTP server shared by http_server.cpp (HTTP sessions,
// listener) and ws_connection.cpp (WebSocket connections): the state every
// connection sees and the one error funnel. Includes Beast: only for these
// two translation units.
#pragma once

#include <atomic>
#include <cstdio>
#include <map>
#include <memory>
#include <string>

#include <boost/asio/ssl.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>

#include "grasplab/server/http_server.hpp"
#include "grasplab/server/metrics.hpp"
#include "grasplab/server/websocket.hpp"

namespace grasplab::server::detail {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
namespace ssl = net::ssl;

// State shared by the listener and all sessions; sessions hold a shared_ptr
// so it outlives the last of them.
struct Shared {
  HttpServerOptions opt;
  HttpHandler handler;
  Metrics* metrics = nullptr;
  net::thread_pool* pool = nullptr;
  std::atomic<std::size_t> connections{0};
  std::atomic<std::size_t> websockets{0};
  std::map<std::string, WsEndpoint> ws_endpoints;  // set before start(), read-only after

  void log_line(const std::string& line) const {
    if (opt.log) {
      opt.log(line);
    } else {
      std::fprintf(stderr, "%s\n", line.c_str());
    }
  }
  void count_error(const char* kind) const {
    if (metrics)
      metrics->add("grasplab_http_protocol_errors_total", std::string("kind=\"") + kind + "\"");
  }
  void set_connections_gauge() const {
    if (metrics)
      metrics->set("grasplab_http_connections_active", {}, static_cast<double>(connections.load()));
  }
  void set_websockets_gauge() const {
    if (metrics)
      metrics->set("grasplab_ws_connections_active", {}, static_cast<double>(websockets.load()));
  }
};

// The one error funnel: expected codes (peer closed, aborted on shutdown)
// are ignored, the rest are counted by kind.
inline void fail(const Shared& shared, beast::error_code ec, const char* what) {
  if (ec == net::error::operation_aborted || ec == net::error::eof ||
      ec == http::error::end_of_stream || ec == net::error::connection_reset ||
      ec == ssl::error::stream_truncated)
    return;
  if (ec == beast::error::timeout) {
    shared.count_error("timeout");
    return;
  }
  shared.count_error(what);
}

}  // namespace grasplab::server::detail
