// Where a bot connects: a loopback HTTP(S)/WS URL only. Scripts never send
// requests anywhere but this machine's loopback interface.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "grasplab/core/result.hpp"

namespace grasplab::bots {

struct Endpoint {
  std::string host;        // a loopback literal: 127.x.y.z, ::1 (without brackets) or localhost
  std::uint16_t port = 0;  // 1..65535
  // "http://127.0.0.1:8080": the Origin a browser served by this server sends.
  std::string origin() const;
  // "127.0.0.1:8080" / "[::1]:8080" (the Host header).
  std::string host_port() const;
};

// True for 127.0.0.0/8, ::1 and "localhost".
bool is_loopback_host(std::string_view host);

// Parses "http://HOST:PORT[/]" (also "ws://", or "HOST:PORT" alone). Errors
// (invalid_argument, field "url"): another scheme (https/wss are not spoken
// by the bots), a missing or bad port (1..65535), a path, user info, or a
// host that is not a loopback literal or "localhost" — the bots refuse to
// talk to any other machine.
Result<Endpoint> parse_loopback_url(std::string_view url);

}  // namespace grasplab::bots
