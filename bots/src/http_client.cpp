// Synchronous-looking client over Beast async operations run on a private
// io_context, so that every step has a timeout (tcp_stream timeouts apply to
// async operations only).
#include "grasplab/bots/http_client.hpp"

#include <chrono>
#include <optional>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>

namespace grasplab::bots {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
namespace ssl = net::ssl;
using tcp = net::ip::tcp;

std::string ClientResponse::header(const std::string& lower_name) const {
  for (const auto& [k, v] : headers)
    if (k == lower_name) return v;
  return {};
}

struct HttpClient::Impl {
  std::string host;
  std::uint16_t port;
  ClientOptions opt;
  net::io_context ioc;
  ssl::context ctx{ssl::context::tls_client};
  std::optional<beast::tcp_stream> plain;
  std::optional<beast::ssl_stream<beast::tcp_stream>> secure;
  beast::flat_buffer buffer;
  bool connected = false;

  beast::tcp_stream& lowest() { return opt.tls ? beast::get_lowest_layer(*secure) : *plain; }

  void expire() { lowest().expires_after(std::chrono::milliseconds(opt.timeout_ms)); }

  // runs the queued async work to completion
  void run() {
    ioc.restart();
    ioc.run();
  }

  beast::error_code connect() {
    disconnect();
    beast::error_code ec;
    tcp::resolver resolver(ioc);
    auto results = resolver.resolve(host, std::to_string(port), ec);
    if (ec) return ec;
    if (opt.tls) {
      ctx.set_verify_mode(ssl::verify_none);
      secure.emplace(ioc, ctx);
    } else {
      plain.emplace(ioc);
    }
    expire();
    lowest().async_connect(results, [&](beast::error_code e, const tcp::endpoint&) { ec = e; });
    run();
    if (ec) return ec;
    if (opt.tls) {
      SSL_set_tlsext_host_name(secure->native_handle(), host.c_str());
      expire();
      secure->async_handshake(ssl::stream_base::client, [&](beast::error_code e) { ec = e; });
      run();
      if (ec) return ec;
    }
    connected = true;
    buffer.clear();
    return ec;
  }

  void disconnect() {
    beast::error_code ec;
    if (plain) plain->socket().shutdown(tcp::socket::shutdown_both, ec);
    if (secure) beast::get_lowest_layer(*secure).socket().close(ec);
    plain.reset();
    secure.reset();
    connected = false;
  }

  template <class F>
  void with_stream(F&& f) {
    if (opt.tls) {
      f(*secure);
    } else {
      f(*plain);
    }
  }
};

HttpClient::HttpClient(std::string host, std::uint16_t port, ClientOptions options)
    : impl_(std::make_unique<Impl>()) {
  impl_->host = std::move(host);
  impl_->port = port;
  impl_->opt = options;
}
HttpClient::~HttpClient() {
  if (impl_) impl_->disconnect();
}
HttpClient::HttpClient(HttpClient&&) noexcept = default;
HttpClient& HttpClient::operator=(HttpClient&&) noexcept = default;

void HttpClient::close() {
  impl_->disconnect();
}

Result<ClientResponse> HttpClient::request(
    const std::string& method, const std::string& target, const std::string& body,
    const std::vector<std::pair<std::string, std::string>>& headers) {
  auto& im = *impl_;
  http::request<http::string_body> req;
  req.method_string(method);
  req.target(target);
  req.version(11);
  req.set(http::field::host, im.host + ":" + std::to_string(im.port));
  req.set(http::field::user_agent, "grasplab-client");
  if (!cookies_.empty()) {
    std::string c;
    for (const auto& [k, v] : cookies_) {
      if (!c.empty()) c += "; ";
      c += k + "=" + v;
    }
    req.set(http::field::cookie, c);
  }
  for (const auto& [k, v] : headers) req.set(k, v);
  req.body() = body;
  if (!body.empty() || method == "POST" || method == "PUT" || method == "PATCH")
    req.prepare_payload();
  req.keep_alive(true);

  for (int attempt = 0; attempt < 2; ++attempt) {
    const bool fresh = !im.connected;
    if (!im.connected) {
      if (auto ec = im.connect())
        return make_error("io_error", "connect to " + im.host + ":" + std::to_string(im.port) +
                                          ": " + ec.message());
    }
    beast::error_code ec;
    im.expire();
    im.with_stream([&](auto& s) {
      http::async_write(s, req, [&](beast::error_code e, std::size_t) { ec = e; });
    });
    im.run();
    http::response_parser<http::string_body> parser;
    parser.body_limit(im.opt.max_body_bytes);
    parser.header_limit(1u << 20);
    if (method == "HEAD") parser.skip(true);  // no body follows, whatever Content-Length says
    if (!ec) {
      im.expire();
      im.with_stream([&](auto& s) {
        http::async_read(s, im.buffer, parser, [&](beast::error_code e, std::size_t) { ec = e; });
      });
      im.run();
    }
    if (ec) {
      im.disconnect();
      // a kept-alive connection the server closed: retry once on a new one
      if (!fresh && attempt == 0) continue;
      return make_error("io_error", method + " " + target + ": " + ec.message());
    }
    auto res = parser.release();
    ClientResponse out;
    out.status = static_cast<int>(res.result_int());
    for (const auto& f : res) {
      std::string name(f.name_string());
      for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      std::string value(f.value());
      if (name == "set-cookie") {
        // name=value; attrs... ; Max-Age=0 deletes
        const auto semi = value.find(';');
        const std::string pair = value.substr(0, semi);
        const auto eq = pair.find('=');
        if (eq != std::string::npos) {
          const std::string cname = pair.substr(0, eq);
          const std::string cval = pair.substr(eq + 1);
          if (value.find("Max-Age=0") != std::string::npos || cval.empty()) {
            cookies_.erase(cname);
          } else {
            cookies_[cname] = cval;
          }
        }
      }
      out.headers.emplace_back(std::move(name), std::move(value));
    }
    out.body = std::move(res.body());
    if (!res.keep_alive()) im.disconnect();
    return out;
  }
  return make_error("io_error", method + " " + target + ": connection failed");
}

Result<std::string> HttpClient::raw(const std::string& bytes) {
  auto& im = *impl_;
  if (auto ec = im.connect()) return make_error("io_error", "connect: " + ec.message());
  beast::error_code ec;
  im.expire();
  im.with_stream([&](auto& s) {
    net::async_write(s, net::buffer(bytes), [&](beast::error_code e, std::size_t) { ec = e; });
  });
  im.run();
  std::string out;
  if (!ec) {
    // read until the server closes (or the timeout)
    for (;;) {
      char buf[4096];
      std::size_t n = 0;
      im.expire();
      im.with_stream([&](auto& s) {
        s.async_read_some(net::buffer(buf), [&](beast::error_code e, std::size_t k) {
          ec = e;
          n = k;
        });
      });
      im.run();
      out.append(buf, n);
      if (ec) break;
    }
  }
  im.disconnect();
  if (out.empty() && ec) return make_error("io_error", "raw request: " + ec.message());
  return out;
}

}  // namespace grasplab::bots
