// WsClient: a WebSocket client for the grasplab.v1 endpoint, speaking to
// loopback addresses only. Beast lives in ws_client.cpp; this header has no
// Boost types.
//
// Threading: connect() performs the TCP connect and the upgrade on the
// calling thread (bounded by connect_timeout_ms), then a private thread runs
// the reads and writes. send_* and next() are thread-safe. Inbound text is
// queued up to max_queued_text messages (beyond that the client closes the
// connection: something is badly wrong); inbound binary messages are
// latest-wins like a browser that only paints the newest frame: at most
// max_queued_binary wait, older ones are dropped (and counted).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "grasplab/bots/endpoint.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::bots {

using SteadyTime = std::chrono::steady_clock::time_point;

struct WsMessage {
  bool binary = false;
  std::string text;                // text message (JSON)
  std::vector<std::uint8_t> data;  // binary message (GLBF frame)
  SteadyTime received{};           // when the client's thread read it
};

struct WsOptions {
  Endpoint endpoint;                // must be loopback (checked again in connect)
  std::string target = "/ws";       // request target, e.g. "/ws" or "/ws?watch=12"
  std::string cookie;               // Cookie header value ("grasplab_session=..."), optional
  std::string bearer;               // Authorization: Bearer <token>, optional
  std::string origin;               // Origin header; empty = endpoint.origin()
  int connect_timeout_ms = 10'000;  // connect + upgrade
  std::size_t max_message_bytes = 40u * 1024 * 1024;  // inbound hard limit
  std::size_t max_queued_binary = 8;                  // latest-wins inbound frames
  std::size_t max_queued_text = 50'000;               // inbound text backlog limit
  std::size_t max_outbound_bytes = 8u * 1024 * 1024;  // queued, not yet written
  bool read = true;  // false: never read anything (the load test's slow reader)
  // Called on the client's thread for every binary message as it arrives,
  // before any drop (for frame counting and latency probes). Must be quick.
  std::function<void(std::span<const std::uint8_t>, SteadyTime)> on_binary;
};

struct WsCounters {
  std::uint64_t text_in = 0, binary_in = 0, binary_dropped = 0, bytes_in = 0;
  std::uint64_t text_out = 0, binary_out = 0;
};

class WsClient {
 public:
  // Connects and upgrades. Errors: invalid_argument (not loopback),
  // io_error (connect/handshake), upgrade_refused (the server answered the
  // upgrade with an HTTP status; message carries status and body),
  // timeout.
  static Result<std::unique_ptr<WsClient>> connect(WsOptions options);
  ~WsClient();  // closes (bounded wait) and joins the thread
  WsClient(const WsClient&) = delete;
  WsClient& operator=(const WsClient&) = delete;

  // Queues one message. Errors: closed, busy (outbound queue over its limit).
  Status send_text(std::string message);
  Status send_binary(std::vector<std::uint8_t> message);
  // The next inbound message in order; waits up to timeout_ms (0 = poll).
  // nullopt on timeout, or when closed and nothing is left.
  std::optional<WsMessage> next(int timeout_ms);

  bool is_open() const;
  // Close code the server sent (e.g. 4000 session ended, 4001 replaced,
  // 1008 policy), 1006 for an abnormal end, 0 while open.
  int close_code() const;
  std::string close_reason() const;
  // Sends a close frame (code 1000) and waits up to timeout_ms for the end.
  void close(int timeout_ms = 2000);
  WsCounters counters() const;

  struct Impl;

 private:
  explicit WsClient(std::shared_ptr<Impl> impl);
  std::shared_ptr<Impl> impl_;
};

}  // namespace grasplab::bots
