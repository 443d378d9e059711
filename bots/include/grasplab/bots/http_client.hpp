// HttpClient: a small synchronous HTTP/1.1 client (optionally TLS) with a
// cookie jar and keep-alive, for tests, benchmarks and scripted clients.
// Not thread-safe: one client per thread.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab::bots {

struct ClientResponse {
  int status = 0;
  // lower-case header names; repeated headers (Set-Cookie) keep each value
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  std::string header(const std::string& lower_name) const;
};

struct ClientOptions {
  bool tls = false;         // TLS without certificate verification (tests, loopback)
  int timeout_ms = 30'000;  // per request
  std::size_t max_body_bytes = 256u * 1024 * 1024;
};

class HttpClient {
 public:
  HttpClient(std::string host, std::uint16_t port, ClientOptions options = {});
  ~HttpClient();
  HttpClient(HttpClient&&) noexcept;
  HttpClient& operator=(HttpClient&&) noexcept;

  // Sends one request; reconnects once if the kept-alive connection was
  // closed. Cookies from Set-Cookie are stored and sent back. Extra headers
  // override defaults (Host, User-Agent). Errors: io_error.
  Result<ClientResponse> request(
      const std::string& method, const std::string& target, const std::string& body = {},
      const std::vector<std::pair<std::string, std::string>>& headers = {});
  // Sends raw bytes on a fresh connection and returns the raw reply
  // (for malformed-request tests). Reads until close or timeout.
  Result<std::string> raw(const std::string& bytes);

  // Cookie jar.
  std::map<std::string, std::string>& cookies() { return cookies_; }
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::map<std::string, std::string> cookies_;
};

}  // namespace grasplab::bots
