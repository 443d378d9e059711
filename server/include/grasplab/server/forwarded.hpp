// Client addresses behind reverse proxies (nginx in front of the lab nodes,
// docs/deploy.md). A request's client address is its TCP peer unless that
// peer is a trusted proxy (`grasplab serve --trusted-proxy`); then it is the
// right-most address of X-Forwarded-For that is not itself a trusted proxy.
// Each proxy appends the address it received the request from, so the
// right-most entries are the ones our own proxies wrote; anything further
// left came from the client and may be forged. X-Forwarded-For and
// X-Forwarded-Proto from any other peer are ignored.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab::server {

// One address or CIDR range, IPv4 or IPv6 ("127.0.0.1", "10.0.0.0/8",
// "::1", "fd00::/8"). IPv4 addresses are kept as IPv4-mapped IPv6, so a
// peer seen as "::ffff:10.1.2.3" matches "10.0.0.0/8".
struct IpRange {
  std::array<std::uint8_t, 16> bytes{};
  int prefix_bits = 128;  // of the mapped 128-bit address
  std::string text;       // as given (for logs and errors)
};

// Error "invalid_argument" naming the text when it is not an address or a
// range (prefix 0..32 for IPv4, 0..128 for IPv6; host bits must be zero).
Result<IpRange> parse_ip_range(std::string_view text);

// True when `address` (an IP literal, IPv6 optionally in brackets) lies in
// one of the ranges. Not an address: false.
bool in_ranges(std::string_view address, const std::vector<IpRange>& ranges);

struct ClientAddress {
  std::string address;     // the client as far as trusted proxies vouch for it
  bool https = false;      // X-Forwarded-Proto https from a trusted proxy
  bool via_proxy = false;  // the peer was a trusted proxy
};

// At most this many X-Forwarded-For entries are looked at (from the right).
inline constexpr int kMaxForwardedHops = 32;

ClientAddress client_address(const std::string& peer, std::string_view x_forwarded_for,
                             std::string_view x_forwarded_proto,
                             const std::vector<IpRange>& trusted);

}  // namespace grasplab::server
