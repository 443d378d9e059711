#include "grasplab/server/forwarded.hpp"

#include <arpa/inet.h>

#include <cstring>
#include <optional>

namespace grasplab::server {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// An IP literal as 16 bytes (IPv4 mapped into IPv6); brackets around IPv6
// are accepted, ports are not.
std::optional<std::array<std::uint8_t, 16>> parse_address(std::string_view text, bool* v4) {
  text = trim(text);
  if (text.size() >= 2 && text.front() == '[' && text.back() == ']')
    text = text.substr(1, text.size() - 2);
  if (text.empty() || text.size() > 45) return std::nullopt;
  const std::string s(text);
  std::array<std::uint8_t, 16> out{};
  in_addr a4{};
  if (inet_pton(AF_INET, s.c_str(), &a4) == 1) {
    out[10] = out[11] = 0xff;
    std::memcpy(out.data() + 12, &a4, 4);
    if (v4) *v4 = true;
    return out;
  }
  in6_addr a6{};
  if (inet_pton(AF_INET6, s.c_str(), &a6) == 1) {
    std::memcpy(out.data(), &a6, 16);
    if (v4) *v4 = false;
    return out;
  }
  return std::nullopt;
}

bool matches(const std::array<std::uint8_t, 16>& a, const IpRange& r) {
  int bits = r.prefix_bits;
  for (int i = 0; i < 16 && bits > 0; ++i, bits -= 8) {
    const std::uint8_t mask = bits >= 8 ? 0xff : static_cast<std::uint8_t>(0xff << (8 - bits));
    if ((a[i] & mask) != (r.bytes[i] & mask)) return false;
  }
  return true;
}

bool in_ranges(const std::array<std::uint8_t, 16>& a, const std::vector<IpRange>& ranges) {
  for (const IpRange& r : ranges)
    if (matches(a, r)) return true;
  return false;
}

}  // namespace

Result<IpRange> parse_ip_range(std::string_view text) {
  const std::string_view t = trim(text);
  const auto slash = t.find('/');
  bool v4 = false;
  const auto addr = parse_address(t.substr(0, slash), &v4);
  auto bad = [&](const std::string& why) {
    return make_error("invalid_argument", "'" + std::string(text.substr(0, 64)) + "' is not " + why,
                      "trusted_proxy");
  };
  if (!addr) return bad("an IPv4 or IPv6 address or CIDR range (e.g. 10.0.0.0/8)");
  IpRange r;
  r.bytes = *addr;
  r.text = std::string(t);
  const int max_bits = v4 ? 32 : 128;
  int bits = max_bits;
  if (slash != std::string_view::npos) {
    const std::string_view p = t.substr(slash + 1);
    if (p.empty() || p.size() > 3) return bad("a range with a prefix length");
    bits = 0;
    for (char c : p) {
      if (c < '0' || c > '9') return bad("a range with a numeric prefix length");
      bits = bits * 10 + (c - '0');
    }
    if (bits > max_bits)
      return bad("a range: the prefix length is over " + std::to_string(max_bits));
  }
  r.prefix_bits = v4 ? bits + 96 : bits;
  // host bits must be zero: "10.1.2.3/8" is more likely a typo than meant
  std::array<std::uint8_t, 16> masked = r.bytes;
  int keep = r.prefix_bits;
  for (int i = 0; i < 16; ++i, keep -= 8) {
    const std::uint8_t mask = keep >= 8   ? 0xff
                              : keep <= 0 ? 0
                                          : static_cast<std::uint8_t>(0xff << (8 - keep));
    masked[i] &= mask;
  }
  if (masked != r.bytes) return bad("a range: it has host bits set after the prefix");
  return r;
}

bool in_ranges(std::string_view address, const std::vector<IpRange>& ranges) {
  const auto a = parse_address(address, nullptr);
  return a && in_ranges(*a, ranges);
}

ClientAddress client_address(const std::string& peer, std::string_view x_forwarded_for,
                             std::string_view x_forwarded_proto,
                             const std::vector<IpRange>& trusted) {
  ClientAddress c;
  c.address = peer;
  if (trusted.empty() || !in_ranges(peer, trusted)) return c;
  c.via_proxy = true;
  // the scheme the proxy was reached with (the right-most value: ours)
  std::string_view proto = x_forwarded_proto;
  if (const auto comma = proto.rfind(','); comma != std::string_view::npos)
    proto = proto.substr(comma + 1);
  proto = trim(proto);
  c.https = proto.size() == 5 && (proto[0] | 0x20) == 'h' && (proto[1] | 0x20) == 't' &&
            (proto[2] | 0x20) == 't' && (proto[3] | 0x20) == 'p' && (proto[4] | 0x20) == 's';
  // walk X-Forwarded-For from the right past our own proxies
  std::string_view rest = x_forwarded_for;
  for (int hop = 0; hop < kMaxForwardedHops && !trim(rest).empty(); ++hop) {
    const auto comma = rest.rfind(',');
    const std::string_view entry =
        trim(comma == std::string_view::npos ? rest : rest.substr(comma + 1));
    rest = comma == std::string_view::npos ? std::string_view() : rest.substr(0, comma);
    const auto a = parse_address(entry, nullptr);
    if (!a) break;  // garbage: the last hop we could vouch for stays the client
    c.address = std::string(trim(entry));
    if (c.address.front() == '[') c.address = c.address.substr(1, c.address.size() - 2);
    if (!in_ranges(*a, trusted)) break;  // the first address our proxies did not vouch for
  }
  return c;
}

}  // namespace grasplab::server
