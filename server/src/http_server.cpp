// Beast HTTP(S) listener and sessions. One of the three TUs that include
// Beast (with asio_impl.cpp and http_client.cpp). Structure after Beast's
// advanced server-flex example: a session is a shared_ptr kept alive by its
// pending operation, one strand per connection, do_x / on_x pairs, one
// fail() funnel. Unlike the example, everything is bounded (see header).
#include "grasplab/server/http_server.hpp"
#include "grasplab/core/thread_name.hpp"

#include "http_shared.hpp"
#include "ws_connection.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <openssl/ssl.h>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket/rfc6455.hpp>

namespace grasplab::server {
namespace {

using detail::fail;
using detail::Shared;

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
namespace ssl = net::ssl;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;

std::string json_escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out.push_back(c);
        }
    }
  }
  return out;
}

HttpResponse error_response(int status, std::string_view code, std::string_view message,
                            std::string_view field = {}) {
  HttpResponse r;
  r.status = status;
  r.body = "{\"error\":{\"code\":\"" + json_escape(code) + "\",\"message\":\"" +
           json_escape(message) + "\",\"field\":\"" + json_escape(field) + "\"}}";
  return r;
}

// HTTP status of a refused upgrade, from the endpoint's error code.
int upgrade_refusal_status(const std::string& code) {
  if (code == "unauthenticated") return 401;
  if (code == "bad_origin" || code == "forbidden") return 403;
  if (code == "not_found") return 404;
  if (code == "conflict" || code == "session_ended") return 409;
  if (code == "busy" || code == "io_error" || code == "unavailable") return 503;
  if (code == "internal") return 500;
  return 400;
}

template <class Derived>
class Session {
 public:
  explicit Session(std::shared_ptr<Shared> shared, std::string remote)
      : shared_(std::move(shared)), remote_(std::move(remote)), client_(remote_) {}
  ~Session() {
    shared_->connections--;
    shared_->set_connections_gauge();
  }

  void do_read() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(shared_->opt.max_header_bytes));
    // Beast compares a Content-Length with the body limit while it reads the
    // header, before on_header knows the route: the header is read with the
    // largest limit, and on_header applies the route's own.
    parser_->body_limit(shared_->opt.upload_paths.empty()
                            ? shared_->opt.max_body_bytes
                            : std::max(shared_->opt.max_body_bytes, shared_->opt.max_upload_bytes));
    beast::get_lowest_layer(derived().stream())
        .expires_after(std::chrono::milliseconds(shared_->opt.request_timeout_ms));
    http::async_read_header(
        derived().stream(), buffer_, *parser_,
        beast::bind_front_handler(&Session::on_header, derived().shared_from_this()));
  }

  // The header is in: an upload route gets its larger body limit and time;
  // a client that waits for "100 Continue" (curl does above 1 MiB) gets it.
  void on_header(beast::error_code ec, std::size_t n) {
    if (ec) return on_read(ec, n);
    const auto& h = parser_->get();
    body_limit_ = shared_->opt.max_body_bytes;
    if (h.method() == http::verb::post) {
      std::string_view path(h.target().data(), h.target().size());
      path = path.substr(0, path.find('?'));
      for (const std::string& p : shared_->opt.upload_paths)
        if (path == p) {
          body_limit_ = shared_->opt.max_upload_bytes;
          beast::get_lowest_layer(derived().stream())
              .expires_after(std::chrono::milliseconds(shared_->opt.upload_timeout_ms));
        }
    }
    parser_->body_limit(body_limit_);
    if (auto cl = parser_->content_length(); cl && *cl > body_limit_)
      return on_read(http::error::body_limit, 0);
    if (beast::iequals(h[http::field::expect], "100-continue") && !parser_->is_done()) {
      auto cont =
          std::make_shared<http::response<http::empty_body>>(http::status::continue_, h.version());
      http::async_write(
          derived().stream(), *cont,
          [self = derived().shared_from_this(), cont](beast::error_code wec, std::size_t) {
            if (wec) return fail(*self->shared_, wec, "write");
            self->read_body();
          });
      return;
    }
    read_body();
  }

  void read_body() {
    http::async_read(derived().stream(), buffer_, *parser_,
                     beast::bind_front_handler(&Session::on_read, derived().shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    started_ = std::chrono::steady_clock::now();
    if (ec == http::error::end_of_stream) return derived().do_eof();
    if (ec == http::error::body_limit) {
      shared_->count_error("body_too_large");
      method_ = "?";
      target_ = "?";
      return reply_and_close(error_response(
          413, "body_too_large", "request body exceeds " + std::to_string(body_limit_) + " bytes"));
    }
    if (ec == http::error::header_limit) {
      shared_->count_error("header_too_large");
      method_ = "?";
      target_ = "?";
      return reply_and_close(error_response(
          413, "header_too_large",
          "request headers exceed " + std::to_string(shared_->opt.max_header_bytes) + " bytes"));
    }
    if (ec && ec.category() == http::make_error_code(http::error::bad_target).category() &&
        ec != http::error::partial_message) {
      shared_->count_error("malformed_http");
      method_ = "?";
      target_ = "?";
      return reply_and_close(error_response(400, "malformed_http", "malformed HTTP request"));
    }
    if (ec) return fail(*shared_, ec, "read");

    auto req = parser_->release();
    version_ = req.version();
    keep_alive_ = req.keep_alive();
    head_ = req.method() == http::verb::head;
    method_ = std::string(req.method_string());
    target_ = std::string(req.target());

    HttpRequest hr;
    hr.method = method_;
    hr.target = target_;
    const auto q = target_.find('?');
    auto decoded = percent_decode(std::string_view(target_).substr(0, q));
    if (!decoded || decoded->empty() || decoded->front() != '/') {
      return reply(
          error_response(400, "malformed_path", "request path is not a valid URL path", "path"));
    }
    hr.path = std::move(*decoded);
    if (q != std::string::npos) hr.query = target_.substr(q + 1);
    for (const auto& f : req) {
      std::string name(f.name_string());
      for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      hr.headers.emplace_back(std::move(name), std::string(f.value()));
    }
    hr.body = std::move(req.body());
    hr.peer_address = remote_;
    const ClientAddress client =
        client_address(remote_, hr.header("x-forwarded-for"), hr.header("x-forwarded-proto"),
                       shared_->opt.trusted_proxies);
    hr.remote_address = client.address;
    hr.tls = derived().is_tls() || client.https;
    // log lines name the client; "via" the proxy when there was one
    client_ = client.via_proxy ? client.address + " via " + remote_ : remote_;

    if (beast::websocket::is_upgrade(req)) return upgrade(std::move(req), std::move(hr));

    // handle on the handler pool; the response comes back on our strand
    net::post(*shared_->pool, [self = derived().shared_from_this(), hr = std::move(hr)]() mutable {
      HttpResponse res;
      try {
        res = self->shared_->handler(hr);
      } catch (const std::exception& e) {
        res = error_response(500, "internal", "internal error");
        self->shared_->count_error("handler_exception");
      } catch (...) {
        res = error_response(500, "internal", "internal error");
        self->shared_->count_error("handler_exception");
      }
      auto ex = self->derived().stream().get_executor();
      net::post(ex, [self, res = std::move(res)]() mutable { self->reply(std::move(res)); });
    });
  }

  // A WebSocket upgrade: the endpoint decides on the handler pool (it may
  // use the database); accepted, the stream moves into a WsConnection and
  // this HTTP session ends.
  void upgrade(http::request<http::string_body> req, HttpRequest hr) {
    const auto it = shared_->ws_endpoints.find(hr.path);
    if (it == shared_->ws_endpoints.end())
      return reply_and_close(
          error_response(404, "not_found", "no WebSocket endpoint at this path", "path"));
    using Stream = std::remove_reference_t<decltype(derived().stream())>;
    auto ex = derived().stream().get_executor();
    auto conn =
        make_ws_connection(shared_, hr.remote_address, ex, static_cast<const Stream*>(nullptr));
    auto preq = std::make_shared<http::request<http::string_body>>(std::move(req));
    net::post(*shared_->pool, [self = derived().shared_from_this(), conn, preq, ex,
                               endpoint = it->second, hr = std::move(hr)]() mutable {
      std::optional<Result<std::shared_ptr<WsHandler>>> decided;
      try {
        decided.emplace(endpoint(hr, conn));
      } catch (...) {
        decided.emplace(make_error("internal", "internal error"));
        self->shared_->count_error("handler_exception");
      }
      net::post(ex, [self, conn, preq, d = std::move(*decided)]() mutable {
        if (!d || !*d) {
          const Error e = d ? Error{"internal", "endpoint gave no handler", ""} : d.error();
          return self->reply_and_close(
              error_response(upgrade_refusal_status(e.code), e.code, e.message, e.field));
        }
        self->shared_->log_line(self->client_ + " GET " + self->target_.substr(0, 200) +
                                " 101 websocket");
        conn->accept(std::move(self->derived().stream()), std::move(*preq), std::move(*d));
      });
    });
  }

  void reply_and_close(HttpResponse r) {
    keep_alive_ = false;
    reply(std::move(r));
  }

  void reply(HttpResponse r) {
    res_ = {};
    res_.version(version_);
    res_.result(static_cast<unsigned>(r.status));
    res_.set(http::field::server, "grasplab");
    if (!r.content_type.empty() && (r.status != 204 && r.status != 304))
      res_.set(http::field::content_type, r.content_type);
    for (auto& [k, v] : r.headers) res_.insert(k, v);
    res_.body() = std::move(r.body);
    res_.keep_alive(keep_alive_);
    res_.prepare_payload();
    if (head_) res_.body().clear();  // Content-Length stays that of the GET
    log_target_ = r.log_target.empty() ? target_.substr(0, target_.find('?')) : r.log_target;
    if (log_target_.size() > 200) log_target_.resize(200);
    do_write();
  }

  void do_write() {
    beast::get_lowest_layer(derived().stream())
        .expires_after(std::chrono::milliseconds(shared_->opt.write_timeout_ms));
    http::async_write(derived().stream(), res_,
                      beast::bind_front_handler(&Session::on_write, derived().shared_from_this(),
                                                res_.need_eof()));
  }

  void on_write(bool close, beast::error_code ec, std::size_t bytes) {
    const auto ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started_)
            .count();
    char buf[96];
    std::snprintf(buf, sizeof buf, " %u %zu %.1fms", res_.result_int(), bytes, ms);
    shared_->log_line(client_ + " " + method_ + " " + log_target_ + buf);
    if (ec) return fail(*shared_, ec, "write");
    if (close) return derived().do_eof();
    res_ = {};
    do_read();
  }

 protected:
  std::shared_ptr<Shared> shared_;

 private:
  Derived& derived() { return static_cast<Derived&>(*this); }

  std::string remote_;
  std::string client_;  // for log lines: the client, and the proxy it came through
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::size_t body_limit_ = 0;  // of the request being read
  http::response<http::string_body> res_;
  unsigned version_ = 11;
  bool keep_alive_ = true;
  bool head_ = false;
  std::string method_, target_, log_target_;
  std::chrono::steady_clock::time_point started_{};
};

class PlainSession : public Session<PlainSession>,
                     public std::enable_shared_from_this<PlainSession> {
 public:
  PlainSession(tcp::socket&& socket, std::shared_ptr<Shared> shared, std::string remote)
      : Session(std::move(shared), std::move(remote)), stream_(std::move(socket)) {}
  beast::tcp_stream& stream() { return stream_; }
  bool is_tls() const { return false; }
  void run() {
    net::dispatch(stream_.get_executor(),
                  beast::bind_front_handler(&Session::do_read, shared_from_this()));
  }
  void do_eof() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  }

 private:
  beast::tcp_stream stream_;
};

class TlsSession : public Session<TlsSession>, public std::enable_shared_from_this<TlsSession> {
 public:
  TlsSession(tcp::socket&& socket, ssl::context& ctx, std::shared_ptr<Shared> shared,
             std::string remote)
      : Session(std::move(shared), std::move(remote)), stream_(std::move(socket), ctx) {}
  beast::ssl_stream<beast::tcp_stream>& stream() { return stream_; }
  bool is_tls() const { return true; }
  void run() {
    net::dispatch(stream_.get_executor(),
                  beast::bind_front_handler(&TlsSession::do_handshake, shared_from_this()));
  }
  void do_handshake() {
    beast::get_lowest_layer(stream_).expires_after(
        std::chrono::milliseconds(shared_->opt.request_timeout_ms));
    stream_.async_handshake(
        ssl::stream_base::server,
        beast::bind_front_handler(&TlsSession::on_handshake, shared_from_this()));
  }
  void on_handshake(beast::error_code ec) {
    if (ec) return fail(*shared_, ec, "tls_handshake");
    do_read();
  }
  void do_eof() {
    beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(5));
    stream_.async_shutdown(beast::bind_front_handler(&TlsSession::on_shutdown, shared_from_this()));
  }
  void on_shutdown(beast::error_code ec) {
    if (ec) fail(*shared_, ec, "tls_shutdown");
  }

 private:
  beast::ssl_stream<beast::tcp_stream> stream_;
};

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  Listener(net::io_context& ioc, std::shared_ptr<Shared> shared, ssl::context* tls)
      : ioc_(ioc), acceptor_(ioc), shared_(std::move(shared)), tls_(tls) {}

  Status open(const tcp::endpoint& ep) {
    beast::error_code ec;
    acceptor_.open(ep.protocol(), ec);
    if (!ec) acceptor_.set_option(net::socket_base::reuse_address(true), ec);
    if (!ec) acceptor_.bind(ep, ec);
    if (!ec) acceptor_.listen(net::socket_base::max_listen_connections, ec);
    if (ec)
      return make_error("io_error",
                        "cannot listen on " + ep.address().to_string() + ":" +
                            std::to_string(ep.port()) + ": " + ec.message(),
                        "listen");
    return ok_status();
  }
  std::uint16_t port() const {
    beast::error_code ec;
    auto ep = acceptor_.local_endpoint(ec);
    return ec ? 0 : ep.port();
  }
  void do_accept() {
    acceptor_.async_accept(net::make_strand(ioc_),
                           beast::bind_front_handler(&Listener::on_accept, shared_from_this()));
  }
  void close() {
    beast::error_code ec;
    acceptor_.close(ec);
  }

 private:
  void on_accept(beast::error_code ec, tcp::socket socket) {
    if (ec == net::error::operation_aborted) return;
    if (ec) {
      fail(*shared_, ec, "accept");
    } else if (shared_->connections.load() >= shared_->opt.max_connections) {
      // over the limit: close at once, the client may retry
      if (shared_->metrics) shared_->metrics->add("grasplab_http_connections_rejected_total", {});
      beast::error_code ignored;
      socket.close(ignored);
    } else {
      beast::error_code rec;
      // No Nagle: a camera frame written right after a small reply (the
      // command's ack) would otherwise wait for the client's delayed ACK,
      // 40 ms on Linux, in every command -> frame round.
      socket.set_option(tcp::no_delay(true), rec);
      auto ep = socket.remote_endpoint(rec);
      std::string remote = rec ? std::string("?") : ep.address().to_string();
      shared_->connections++;
      shared_->set_connections_gauge();
      if (tls_) {
        std::make_shared<TlsSession>(std::move(socket), *tls_, shared_, std::move(remote))->run();
      } else {
        std::make_shared<PlainSession>(std::move(socket), shared_, std::move(remote))->run();
      }
    }
    if (acceptor_.is_open()) do_accept();
  }

  net::io_context& ioc_;
  tcp::acceptor acceptor_;
  std::shared_ptr<Shared> shared_;
  ssl::context* tls_;
};

}  // namespace

struct HttpServer::Impl {
  std::shared_ptr<Shared> shared = std::make_shared<Shared>();
  std::unique_ptr<net::io_context> ioc;
  std::unique_ptr<net::thread_pool> pool;
  std::unique_ptr<ssl::context> tls;
  std::shared_ptr<Listener> listener;
  std::vector<std::thread> threads;
  std::uint16_t port = 0;
  std::mutex mu;
  bool running = false;
};

HttpServer::HttpServer(HttpServerOptions options, HttpHandler handler, Metrics* metrics)
    : impl_(std::make_unique<Impl>()) {
  impl_->shared->opt = std::move(options);
  impl_->shared->handler = std::move(handler);
  impl_->shared->metrics = metrics;
  if (metrics) {
    metrics->describe("grasplab_http_connections_active", "Open HTTP connections.", "gauge");
    metrics->describe("grasplab_http_connections_rejected_total",
                      "Connections closed at accept because max_connections was reached.",
                      "counter");
    metrics->describe("grasplab_ws_connections_active", "Open WebSocket connections.", "gauge");
    metrics->describe("grasplab_http_protocol_errors_total",
                      "Requests or connections that failed below the application, by kind.",
                      "counter");
  }
}

HttpServer::~HttpServer() {
  stop();
}

Result<std::uint16_t> HttpServer::start() {
  std::lock_guard lock(impl_->mu);
  if (impl_->running) return impl_->port;
  auto& opt = impl_->shared->opt;
  if (opt.io_threads < 1 || opt.io_threads > 64)
    return make_error("invalid_argument", "io_threads must be in [1, 64]", "io_threads");
  if (opt.handler_threads < 1 || opt.handler_threads > 256)
    return make_error("invalid_argument", "handler_threads must be in [1, 256]", "handler_threads");
  if (opt.max_connections < 1)
    return make_error("invalid_argument", "max_connections must be >= 1", "max_connections");
  if (opt.max_header_bytes < 512 || opt.max_header_bytes > (1u << 20))
    return make_error("invalid_argument", "max_header_bytes must be in [512, 1048576]",
                      "max_header_bytes");
  if (opt.max_upload_bytes < opt.max_body_bytes || opt.max_upload_bytes > (1ull << 30))
    return make_error("invalid_argument", "max_upload_bytes must be in [max_body_bytes, 1 GiB]",
                      "max_upload_bytes");
  if (opt.upload_timeout_ms < 10)
    return make_error("invalid_argument", "upload_timeout_ms must be >= 10 ms",
                      "upload_timeout_ms");
  if (opt.request_timeout_ms < 10 || opt.write_timeout_ms < 10)
    return make_error("invalid_argument", "timeouts must be >= 10 ms", "request_timeout_ms");
  if (opt.ws_max_message_bytes < 1024 || opt.ws_max_message_bytes > (16u << 20))
    return make_error("invalid_argument", "ws_max_message_bytes must be in [1024, 16777216]",
                      "ws_max_message_bytes");
  if (opt.ws_max_text_backlog_bytes < 4096 || opt.ws_write_timeout_ms < 10 ||
      opt.ws_idle_timeout_ms < 100)
    return make_error("invalid_argument",
                      "ws_max_text_backlog_bytes >= 4096, ws timeouts >= 10/100 ms",
                      "ws_max_text_backlog_bytes");
  if (!impl_->shared->handler)
    return make_error("invalid_argument", "no request handler", "handler");

  beast::error_code ec;
  const auto address = net::ip::make_address(opt.address, ec);
  if (ec)
    return make_error("invalid_argument", "not an IP address: '" + opt.address + "'", "address");

  // TLS context from PEM files, TLS 1.2 or newer only
  if (!opt.tls_cert_file.empty() || !opt.tls_key_file.empty()) {
    if (opt.tls_cert_file.empty() || opt.tls_key_file.empty())
      return make_error("invalid_argument", "TLS needs both a certificate and a key file",
                        opt.tls_cert_file.empty() ? "tls_cert" : "tls_key");
    auto ctx = std::make_unique<ssl::context>(ssl::context::tls_server);
    ctx->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 |
                     ssl::context::no_sslv3 | ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 |
                     ssl::context::single_dh_use);
    ctx->use_certificate_chain_file(opt.tls_cert_file, ec);
    if (ec)
      return make_error("tls_error",
                        "cannot load TLS certificate '" + opt.tls_cert_file + "': " + ec.message(),
                        "tls_cert");
    ctx->use_private_key_file(opt.tls_key_file, ssl::context::pem, ec);
    if (ec)
      return make_error("tls_error",
                        "cannot load TLS key '" + opt.tls_key_file + "': " + ec.message(),
                        "tls_key");
    if (SSL_CTX_check_private_key(ctx->native_handle()) != 1)
      return make_error("tls_error", "TLS key does not match the certificate", "tls_key");
    impl_->tls = std::move(ctx);
  }

  impl_->ioc = std::make_unique<net::io_context>(opt.io_threads);
  impl_->pool = std::make_unique<net::thread_pool>(static_cast<std::size_t>(opt.handler_threads));
  impl_->shared->pool = impl_->pool.get();
  impl_->listener = std::make_shared<Listener>(*impl_->ioc, impl_->shared, impl_->tls.get());
  if (auto st = impl_->listener->open(tcp::endpoint(address, opt.port)); !st) {
    impl_->listener.reset();
    impl_->pool.reset();
    impl_->ioc.reset();
    impl_->tls.reset();
    return st.error();
  }
  impl_->port = impl_->listener->port();
  impl_->listener->do_accept();
  for (int i = 0; i < opt.io_threads; ++i)
    impl_->threads.emplace_back([ioc = impl_->ioc.get()] {
      set_thread_name("http-io");
      ioc->run();
    });
  impl_->running = true;
  return impl_->port;
}

void HttpServer::stop() {
  std::lock_guard lock(impl_->mu);
  if (!impl_->running) return;
  net::post(*impl_->ioc, [l = impl_->listener] { l->close(); });
  impl_->ioc->stop();
  for (auto& t : impl_->threads) t.join();
  impl_->threads.clear();
  // handlers still running finish; what they post back is dropped with the ioc
  impl_->pool->join();
  impl_->listener.reset();
  impl_->ioc.reset();
  impl_->pool.reset();
  impl_->tls.reset();
  impl_->running = false;
}

void HttpServer::set_websocket_endpoint(std::string path, WsEndpoint endpoint) {
  std::lock_guard lock(impl_->mu);
  impl_->shared->ws_endpoints[std::move(path)] = std::move(endpoint);
}

std::uint16_t HttpServer::port() const {
  return impl_->port;
}
bool HttpServer::tls() const {
  return impl_->tls != nullptr;
}

}  // namespace grasplab::server
