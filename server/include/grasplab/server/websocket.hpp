// WebSocket endpoints of the HttpServer, independent of Beast: the server
// does the upgrade, framing, backpressure and timeouts; an endpoint decides
// who may connect and what the messages mean (the live lab in server/lab/).
//
// Threading:
//   - The WsEndpoint is called on a handler thread (it may use the
//     database); it sees the upgrade request and the channel the
//     connection will use, and returns a handler or an error.
//   - WsHandler::on_text / on_binary / next_binary / on_close are called on
//     the connection's strand, one at a time; they must not block.
//   - WsChannel methods are thread-safe (post to the strand) and never
//     block; they may be called from any thread, e.g. an environment
//     worker's.
//   - Ownership: the connection owns its handler; a handler keeps its
//     channel as a std::weak_ptr (a shared_ptr would be a cycle).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/server/http_types.hpp"

namespace grasplab::server {

// Close codes (RFC 6455 §7.4 and application codes 4000..4999).
inline constexpr int kWsCloseNormal = 1000;
inline constexpr int kWsCloseGoingAway = 1001;  // server shutting down
inline constexpr int kWsClosePolicy = 1008;     // e.g. the client reads too slowly
inline constexpr int kWsCloseTooBig = 1009;     // message over the hard limit
inline constexpr int kWsCloseInternal = 1011;
inline constexpr int kWsCloseSessionEnded = 4000;  // the participant's session ended
inline constexpr int kWsCloseReplaced = 4001;      // a newer connection took this session over

// The server side of one open WebSocket.
class WsChannel {
 public:
  virtual ~WsChannel() = default;
  // Queues a text message (JSON). Text is never dropped: when the queued
  // text exceeds the connection's backlog limit (the client stopped
  // reading) the connection is closed with kWsClosePolicy instead.
  virtual void send_text(std::string message) = 0;
  // Newer binary content may be available: when the writer is idle it calls
  // WsHandler::next_binary() until that returns null (latest-wins pull).
  virtual void wake() = 0;
  // Sends a close frame after the queued text. reason ≤ 120 bytes.
  virtual void close(int code, std::string reason) = 0;
  // Remote address of the connection (for logs).
  virtual const std::string& remote() const = 0;
};

class WsHandler {
 public:
  virtual ~WsHandler() = default;
  // One complete text message (size ≤ HttpServerOptions::ws_max_message_bytes).
  virtual void on_text(std::string_view message) = 0;
  // One complete binary message (the live protocol refuses them; say so).
  virtual void on_binary(std::size_t bytes) = 0;
  // The next binary message to send, or null when nothing newer is waiting.
  virtual std::shared_ptr<const std::vector<std::uint8_t>> next_binary() = 0;
  // The binary message last returned by next_binary() was written to the
  // socket (handed to the kernel: `bytes`, the write took `write_ms` wall
  // ms). The stream adaptation measures with it; default: nothing.
  virtual void on_binary_written(std::size_t bytes, double write_ms) {
    (void)bytes;
    (void)write_ms;
  }
  // The connection is gone (either side closed, error or shutdown). Last call.
  virtual void on_close() = 0;
};

// Decides on an upgrade request. On error the client gets an HTTP response
// with the error's JSON body; status from the code: unauthenticated 401,
// bad_origin / forbidden 403, not_found 404, conflict / session_ended 409,
// busy 503, anything else 400.
using WsEndpoint = std::function<Result<std::shared_ptr<WsHandler>>(
    const HttpRequest& request, std::shared_ptr<WsChannel> channel)>;

}  // namespace grasplab::server
