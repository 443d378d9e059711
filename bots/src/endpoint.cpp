#include "grasplab/bots/endpoint.hpp"

#include <charconv>

namespace grasplab::bots {

std::string Endpoint::host_port() const {
  const bool v6 = host.find(':') != std::string::npos;
  return (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

std::string Endpoint::origin() const {
  return "http://" + host_port();
}

bool is_loopback_host(std::string_view host) {
  if (host == "localhost" || host == "::1") return true;
  // dotted quad with first octet 127
  int parts = 0;
  std::size_t i = 0;
  int first = -1;
  while (i <= host.size()) {
    const std::size_t dot = host.find('.', i);
    const std::string_view part =
        host.substr(i, dot == std::string_view::npos ? std::string_view::npos : dot - i);
    if (part.empty() || part.size() > 3) return false;
    int v = 0;
    auto [p, ec] = std::from_chars(part.data(), part.data() + part.size(), v);
    if (ec != std::errc() || p != part.data() + part.size() || v < 0 || v > 255) return false;
    if (parts == 0) first = v;
    ++parts;
    if (dot == std::string_view::npos) break;
    i = dot + 1;
  }
  return parts == 4 && first == 127;
}

Result<Endpoint> parse_loopback_url(std::string_view url) {
  std::string_view rest = url;
  const std::size_t scheme_end = rest.find("://");
  if (scheme_end != std::string_view::npos) {
    const std::string_view scheme = rest.substr(0, scheme_end);
    if (scheme != "http" && scheme != "ws")
      return make_error("invalid_argument",
                        "url scheme '" + std::string(scheme) + "' is not supported (http or ws)",
                        "url");
    rest.remove_prefix(scheme_end + 3);
  }
  if (!rest.empty() && rest.back() == '/') rest.remove_suffix(1);
  if (rest.find('/') != std::string_view::npos || rest.find('@') != std::string_view::npos ||
      rest.find('?') != std::string_view::npos)
    return make_error("invalid_argument", "url must be scheme://host:port without a path", "url");
  std::string_view host, port;
  if (!rest.empty() && rest.front() == '[') {
    const std::size_t close = rest.find(']');
    if (close == std::string_view::npos || close + 1 >= rest.size() || rest[close + 1] != ':')
      return make_error("invalid_argument", "url needs [v6-address]:port", "url");
    host = rest.substr(1, close - 1);
    port = rest.substr(close + 2);
  } else {
    const std::size_t colon = rest.rfind(':');
    if (colon == std::string_view::npos)
      return make_error("invalid_argument", "url needs an explicit port (host:port)", "url");
    host = rest.substr(0, colon);
    port = rest.substr(colon + 1);
  }
  int p = 0;
  auto [ptr, ec] = std::from_chars(port.data(), port.data() + port.size(), p);
  if (port.empty() || ec != std::errc() || ptr != port.data() + port.size() || p < 1 || p > 65535)
    return make_error("out_of_range", "url port must be 1..65535", "url");
  if (!is_loopback_host(host))
    return make_error("invalid_argument",
                      "host '" + std::string(host) +
                          "' is not a loopback address (127.0.0.0/8, ::1, localhost); bots only "
                          "connect to this machine",
                      "url");
  return Endpoint{std::string(host), static_cast<std::uint16_t>(p)};
}

}  // namespace grasplab::bots
