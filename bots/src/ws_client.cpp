// The only translation unit of bots/ that includes Beast (separate
// compilation: the implementation is compiled once in grasplab_server).
#include "grasplab/bots/ws_client.hpp"

#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

#include <boost/asio/connect.hpp>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

namespace grasplab::bots {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

struct OutMessage {
  bool binary = false;
  std::string text;
  std::vector<std::uint8_t> data;
  std::size_t size() const { return binary ? data.size() : text.size(); }
};

// Handlers capture the raw Impl pointer: the WsClient destructor stops and
// drains the io_context before the Impl goes away.
struct WsClient::Impl {
  WsOptions opt;
  net::io_context ioc;
  std::optional<net::executor_work_guard<net::io_context::executor_type>> work;
  websocket::stream<beast::tcp_stream> ws{ioc};
  beast::flat_buffer buffer;
  std::thread thread;

  // io thread only
  std::deque<OutMessage> out;
  bool writing = false;
  bool closing = false;

  // shared (mutex)
  mutable std::mutex mu;
  std::condition_variable cv;
  std::deque<WsMessage> inbox;
  std::size_t queued_binary = 0;
  std::size_t out_bytes = 0;
  bool open = false;
  int code = 0;
  std::string reason;
  WsCounters counters;

  void finish(int c, std::string why) {
    {
      std::lock_guard lock(mu);
      if (open) {
        open = false;
        code = c;
        reason = std::move(why);
      }
    }
    cv.notify_all();
  }

  // ---- reads ----------------------------------------------------------
  void do_read() {
    ws.async_read(buffer, [this](beast::error_code ec, std::size_t n) { on_read(ec, n); });
  }
  void on_read(beast::error_code ec, std::size_t n) {
    if (ec) {
      if (ec == websocket::error::closed) {
        finish(ws.reason().code, std::string(ws.reason().reason.c_str()));
      } else {
        finish(1006, ec.message());
      }
      return;
    }
    WsMessage m;
    m.received = std::chrono::steady_clock::now();
    m.binary = ws.got_binary();
    const auto bytes = buffer.cdata();
    const auto* p = static_cast<const std::uint8_t*>(bytes.data());
    if (m.binary) {
      m.data.assign(p, p + bytes.size());
      if (opt.on_binary) opt.on_binary(std::span<const std::uint8_t>(m.data), m.received);
    } else {
      m.text.assign(reinterpret_cast<const char*>(p), bytes.size());
    }
    buffer.consume(buffer.size());
    bool overflow = false;
    {
      std::lock_guard lock(mu);
      counters.bytes_in += n;
      if (m.binary) {
        ++counters.binary_in;
        // latest-wins: drop the oldest waiting binary message
        if (queued_binary >= opt.max_queued_binary) {
          for (auto it = inbox.begin(); it != inbox.end(); ++it)
            if (it->binary) {
              inbox.erase(it);
              --queued_binary;
              ++counters.binary_dropped;
              break;
            }
        }
        ++queued_binary;
      } else {
        ++counters.text_in;
        overflow = inbox.size() - queued_binary >= opt.max_queued_text;
      }
      if (!overflow) inbox.push_back(std::move(m));
    }
    cv.notify_all();
    if (overflow) {
      start_close(1008, "client inbox over its limit");
      return;
    }
    do_read();
  }

  // ---- writes (io thread) ---------------------------------------------
  void enqueue(OutMessage m) {
    out.push_back(std::move(m));
    if (!writing) do_write();
  }
  void do_write() {
    if (out.empty() || closing) {
      writing = false;
      return;
    }
    writing = true;
    OutMessage& m = out.front();
    ws.binary(m.binary);
    auto handler = [this](beast::error_code ec, std::size_t) { on_write(ec); };
    if (m.binary) {
      ws.async_write(net::buffer(m.data), handler);
    } else {
      ws.async_write(net::buffer(m.text), handler);
    }
  }
  void on_write(beast::error_code ec) {
    {
      std::lock_guard lock(mu);
      out_bytes -= std::min(out_bytes, out.front().size());
      if (out.front().binary) {
        ++counters.binary_out;
      } else {
        ++counters.text_out;
      }
    }
    out.pop_front();
    if (ec) {
      writing = false;
      finish(1006, "write: " + ec.message());
      beast::error_code ignored;
      beast::get_lowest_layer(ws).socket().close(ignored);
      return;
    }
    do_write();
  }

  void start_close(int c, std::string why) {
    if (closing) return;
    closing = true;
    // a close frame may not overlap a pending write; Beast queues it
    ws.async_close(
        websocket::close_reason(static_cast<websocket::close_code>(c), why.substr(0, 120)),
        [this, c, why](beast::error_code) {
          finish(c, why);
          beast::error_code ignored;
          beast::get_lowest_layer(ws).socket().close(ignored);
        });
  }
};

WsClient::WsClient(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}

Result<std::unique_ptr<WsClient>> WsClient::connect(WsOptions options) {
  if (!is_loopback_host(options.endpoint.host))
    return make_error("invalid_argument",
                      "host '" + options.endpoint.host + "' is not a loopback address", "url");
  if (options.endpoint.port == 0) return make_error("out_of_range", "port must be 1..65535", "url");
  auto im = std::make_shared<Impl>();
  im->opt = std::move(options);
  Impl& m = *im;
  const std::string origin = m.opt.origin.empty() ? m.opt.endpoint.origin() : m.opt.origin;
  const auto deadline = std::chrono::milliseconds(m.opt.connect_timeout_ms);

  // resolve (loopback literals resolve locally) and connect
  beast::error_code ec;
  tcp::resolver resolver(m.ioc);
  auto results = resolver.resolve(m.opt.endpoint.host, std::to_string(m.opt.endpoint.port), ec);
  if (ec) return make_error("io_error", "resolve " + m.opt.endpoint.host + ": " + ec.message());
  for (const auto& r : results)
    if (!r.endpoint().address().is_loopback())
      return make_error("invalid_argument",
                        m.opt.endpoint.host + " resolves to a non-loopback address", "url");
  auto& stream = beast::get_lowest_layer(m.ws);
  stream.expires_after(deadline);
  stream.async_connect(results, [&](beast::error_code e, const tcp::endpoint&) { ec = e; });
  m.ioc.run();
  m.ioc.restart();
  if (ec)
    return make_error(ec == beast::error::timeout ? "timeout" : "io_error",
                      "connect " + m.opt.endpoint.host_port() + ": " + ec.message());
  // as browsers do: commands go out at once, not after the server's delayed ACK
  beast::error_code nd;
  stream.socket().set_option(tcp::no_delay(true), nd);

  // upgrade, with the browser's headers
  m.ws.set_option(websocket::stream_base::decorator([&m, origin](websocket::request_type& req) {
    req.set(http::field::user_agent, "grasplab-bot");
    req.set(http::field::origin, origin);
    if (!m.opt.cookie.empty()) req.set(http::field::cookie, m.opt.cookie);
    if (!m.opt.bearer.empty()) req.set(http::field::authorization, "Bearer " + m.opt.bearer);
  }));
  m.ws.read_message_max(m.opt.max_message_bytes);
  m.ws.auto_fragment(false);
  websocket::response_type response;
  stream.expires_after(deadline);
  m.ws.async_handshake(response, m.opt.endpoint.host_port(), m.opt.target,
                       [&](beast::error_code e) { ec = e; });
  m.ioc.run();
  m.ioc.restart();
  if (ec) {
    if (ec == websocket::error::upgrade_declined) {
      std::string body = response.body();
      if (body.size() > 400) body.resize(400);
      return make_error("upgrade_refused", "upgrade refused with HTTP " +
                                               std::to_string(response.result_int()) + ": " + body);
    }
    return make_error(ec == beast::error::timeout ? "timeout" : "io_error",
                      "websocket handshake: " + ec.message());
  }
  stream.expires_never();
  // the server pings idle connections; answer is automatic. A dead server
  // is noticed through the idle timeout.
  websocket::stream_base::timeout t{};
  t.handshake_timeout = deadline;
  t.idle_timeout = std::chrono::seconds(60);
  t.keep_alive_pings = true;
  m.ws.set_option(t);
  m.open = true;
  if (m.opt.read) m.do_read();
  m.work.emplace(net::make_work_guard(m.ioc));
  m.thread = std::thread([p = im.get()] {
    try {
      p->ioc.run();
    } catch (...) {
      p->finish(1011, "client thread failed");
    }
  });
  return std::unique_ptr<WsClient>(new WsClient(std::move(im)));
}

WsClient::~WsClient() {
  if (!impl_) return;
  Impl& m = *impl_;
  close(2000);
  m.work.reset();
  m.ioc.stop();
  if (m.thread.joinable()) m.thread.join();
  // abort what is still pending and let its handlers run (bounded)
  beast::error_code ignored;
  beast::get_lowest_layer(m.ws).socket().close(ignored);
  m.ioc.restart();
  m.ioc.run_for(std::chrono::milliseconds(500));
}

Status WsClient::send_text(std::string message) {
  Impl& m = *impl_;
  {
    std::lock_guard lock(m.mu);
    if (!m.open) return make_error("closed", "the connection is closed");
    if (m.out_bytes + message.size() > m.opt.max_outbound_bytes)
      return make_error("busy", "outbound queue full");
    m.out_bytes += message.size();
  }
  OutMessage o;
  o.text = std::move(message);
  net::post(m.ioc, [im = impl_.get(), o = std::move(o)]() mutable { im->enqueue(std::move(o)); });
  return ok_status();
}

Status WsClient::send_binary(std::vector<std::uint8_t> message) {
  Impl& m = *impl_;
  {
    std::lock_guard lock(m.mu);
    if (!m.open) return make_error("closed", "the connection is closed");
    if (m.out_bytes + message.size() > m.opt.max_outbound_bytes)
      return make_error("busy", "outbound queue full");
    m.out_bytes += message.size();
  }
  OutMessage o;
  o.binary = true;
  o.data = std::move(message);
  net::post(m.ioc, [im = impl_.get(), o = std::move(o)]() mutable { im->enqueue(std::move(o)); });
  return ok_status();
}

std::optional<WsMessage> WsClient::next(int timeout_ms) {
  Impl& m = *impl_;
  std::unique_lock lock(m.mu);
  m.cv.wait_for(lock, std::chrono::milliseconds(std::max(0, timeout_ms)),
                [&] { return !m.inbox.empty() || !m.open; });
  if (m.inbox.empty()) return std::nullopt;
  WsMessage msg = std::move(m.inbox.front());
  m.inbox.pop_front();
  if (msg.binary) --m.queued_binary;
  return msg;
}

bool WsClient::is_open() const {
  std::lock_guard lock(impl_->mu);
  return impl_->open;
}
int WsClient::close_code() const {
  std::lock_guard lock(impl_->mu);
  return impl_->code;
}
std::string WsClient::close_reason() const {
  std::lock_guard lock(impl_->mu);
  return impl_->reason;
}
WsCounters WsClient::counters() const {
  std::lock_guard lock(impl_->mu);
  return impl_->counters;
}

void WsClient::close(int timeout_ms) {
  Impl& m = *impl_;
  if (!is_open()) return;
  net::post(m.ioc, [im = impl_.get()] { im->start_close(1000, "bye"); });
  std::unique_lock lock(m.mu);
  m.cv.wait_for(lock, std::chrono::milliseconds(std::max(0, timeout_ms)), [&] { return !m.open; });
  if (m.open) {
    m.open = false;
    m.code = 1006;
    m.reason = "close timed out";
  }
}

}  // namespace grasplab::bots
