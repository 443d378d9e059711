// Test helper: a WebSocket client (Beast) for the live-lab tests. Connects
// to the real server on 127.0.0.1, then reads on its own thread into an
// inbox of JSON text messages and counts/keeps the binary frames.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace grasplab::lab::testing {

using json = nlohmann::json;
using namespace std::chrono_literals;

struct WsConnectResult;

class WsTestClient {
 public:
  // Opens ws://127.0.0.1:<port><target>. `read` false = never read anything
  // after the handshake (a client that stopped reading).
  struct Options {
    std::string target = "/ws";
    std::string cookie;  // Cookie header value, e.g. "grasplab_session=..."
    std::string origin;  // Origin header; empty = none
    bool read = true;
    int receive_buffer_bytes = 0;  // SO_RCVBUF (0 = default)
  };
  // On refusal returns null and sets http_status (0 on transport errors) and error.
  static std::unique_ptr<WsTestClient> connect(std::uint16_t port, const Options& options,
                                               int* http_status = nullptr,
                                               std::string* error = nullptr);
  ~WsTestClient();

  void send(const json& message);
  void send_text(std::string text);
  void send_binary(std::vector<std::uint8_t> bytes);

  // Text messages received so far (parsed; unparsable ones as {"_raw":...}).
  std::size_t size() const;
  json at(std::size_t i) const;
  std::vector<json> all(const std::string& type) const;
  std::optional<json> wait(const std::function<bool(const json&)>& pred,
                           std::chrono::milliseconds timeout = 60s, std::size_t from = 0) const;
  std::optional<json> wait_type(const std::string& type, std::chrono::milliseconds timeout = 60s,
                                std::size_t from = 0) const;
  // Sends `message` with id = a fresh id and waits for its ack or error.
  std::optional<json> request(json message, std::chrono::milliseconds timeout = 30s);

  // Binary messages: counts by kind (1 camera JPEG, 2 object clouds) and the newest of each.
  std::uint64_t binary_count(int kind) const;
  std::vector<std::uint8_t> latest_binary(int kind) const;
  // Waits until binary_count(kind) >= n.
  bool wait_binary(int kind, std::uint64_t n, std::chrono::milliseconds timeout = 60s) const;

  bool closed() const;
  int close_code() const;  // 0 while open / unknown
  bool wait_closed(std::chrono::milliseconds timeout = 30s) const;

  struct Impl;

 private:
  explicit WsTestClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  std::int64_t next_id_ = 1000;
};

}  // namespace grasplab::lab::testing
