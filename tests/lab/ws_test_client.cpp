#include "ws_test_client.hpp"

#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

namespace grasplab::lab::testing {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

struct WsTestClient::Impl {
  net::io_context ioc;
  websocket::stream<beast::tcp_stream> ws{net::make_strand(ioc)};
  beast::flat_buffer buffer;
  std::thread thread;
  std::deque<std::pair<bool, std::string>> out;  // (binary, bytes)
  bool writing = false;

  mutable std::mutex mu;
  mutable std::condition_variable cv;
  std::vector<json> texts;
  std::uint64_t counts[3] = {0, 0, 0};
  std::vector<std::uint8_t> latest[3];
  bool is_closed = false;
  int code = 0;

  void do_read() {
    ws.async_read(buffer, [this](beast::error_code ec, std::size_t) {
      if (ec) {
        std::lock_guard lock(mu);
        is_closed = true;
        code = ws.reason().code;
        cv.notify_all();
        return;
      }
      const auto data = buffer.cdata();
      const auto* p = static_cast<const std::uint8_t*>(data.data());
      {
        std::lock_guard lock(mu);
        if (ws.got_text()) {
          std::string s(reinterpret_cast<const char*>(p), data.size());
          try {
            texts.push_back(json::parse(s));
          } catch (...) {
            texts.push_back(json{{"_raw", s}});
          }
        } else if (data.size() >= 7) {
          const int kind = p[5];  // header: magic(4) version(1) kind(1), binary_frames.hpp
          if (kind >= 1 && kind <= 2) {
            counts[kind]++;
            latest[kind].assign(p, p + data.size());
          }
        }
        cv.notify_all();
      }
      buffer.consume(buffer.size());
      do_read();
    });
  }

  void queue(bool binary, std::string bytes) {
    net::post(ws.get_executor(), [this, binary, b = std::move(bytes)]() mutable {
      out.emplace_back(binary, std::move(b));
      if (!writing) do_write();
    });
  }
  void do_write() {
    if (out.empty()) {
      writing = false;
      return;
    }
    writing = true;
    ws.binary(out.front().first);
    ws.async_write(net::buffer(out.front().second), [this](beast::error_code ec, std::size_t) {
      out.pop_front();
      if (ec) {
        writing = false;
        return;
      }
      do_write();
    });
  }
};

std::unique_ptr<WsTestClient> WsTestClient::connect(std::uint16_t port, const Options& options,
                                                    int* http_status, std::string* error) {
  auto impl = std::make_unique<Impl>();
  if (http_status) *http_status = 0;
  try {
    tcp::resolver resolver(impl->ioc);
    auto& layer = beast::get_lowest_layer(impl->ws);
    layer.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
    if (options.receive_buffer_bytes > 0)
      layer.socket().set_option(
          net::socket_base::receive_buffer_size(options.receive_buffer_bytes));
    impl->ws.set_option(websocket::stream_base::decorator([options](websocket::request_type& req) {
      if (!options.cookie.empty()) req.set(beast::http::field::cookie, options.cookie);
      if (!options.origin.empty()) req.set(beast::http::field::origin, options.origin);
    }));
    impl->ws.read_message_max(64u << 20);
    // async handshake run to completion: Beast 1.74's synchronous handshake
    // does not hand back the HTTP response of a refused upgrade
    websocket::response_type res;
    beast::error_code ec;
    impl->ws.async_handshake(res, "127.0.0.1:" + std::to_string(port), options.target,
                             [&ec](beast::error_code e) { ec = e; });
    impl->ioc.run();
    impl->ioc.restart();
    if (ec) {
      if (http_status) *http_status = static_cast<int>(res.result_int());
      if (error) *error = ec.message() + ": " + res.body();

      return nullptr;
    }
    if (http_status) *http_status = 101;
  } catch (const std::exception& e) {
    if (error) *error = e.what();
    return nullptr;
  }
  Impl* raw = impl.get();
  if (options.read) raw->do_read();
  raw->thread = std::thread([raw] {
    auto guard = net::make_work_guard(raw->ioc);
    raw->ioc.run();
  });
  return std::unique_ptr<WsTestClient>(new WsTestClient(std::move(impl)));
}

WsTestClient::WsTestClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

WsTestClient::~WsTestClient() {
  net::post(impl_->ws.get_executor(), [i = impl_.get()] {
    beast::error_code ec;
    beast::get_lowest_layer(i->ws).socket().close(ec);
    i->ioc.stop();
  });
  if (impl_->thread.joinable()) impl_->thread.join();
}

void WsTestClient::send(const json& message) {
  send_text(message.dump());
}
void WsTestClient::send_text(std::string text) {
  impl_->queue(false, std::move(text));
}
void WsTestClient::send_binary(std::vector<std::uint8_t> bytes) {
  impl_->queue(true, std::string(bytes.begin(), bytes.end()));
}

std::size_t WsTestClient::size() const {
  std::lock_guard lock(impl_->mu);
  return impl_->texts.size();
}
json WsTestClient::at(std::size_t i) const {
  std::lock_guard lock(impl_->mu);
  return impl_->texts.at(i);
}
std::vector<json> WsTestClient::all(const std::string& type) const {
  std::lock_guard lock(impl_->mu);
  std::vector<json> out;
  for (const json& j : impl_->texts)
    if (j.value("type", "") == type) out.push_back(j);
  return out;
}

std::optional<json> WsTestClient::wait(const std::function<bool(const json&)>& pred,
                                       std::chrono::milliseconds timeout, std::size_t from) const {
  std::unique_lock lock(impl_->mu);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::size_t i = from;
  for (;;) {
    for (; i < impl_->texts.size(); ++i)
      if (pred(impl_->texts[i])) return impl_->texts[i];
    if (impl_->is_closed) return std::nullopt;
    if (impl_->cv.wait_until(lock, deadline) == std::cv_status::timeout) {
      for (; i < impl_->texts.size(); ++i)
        if (pred(impl_->texts[i])) return impl_->texts[i];
      return std::nullopt;
    }
  }
}

std::optional<json> WsTestClient::wait_type(const std::string& type,
                                            std::chrono::milliseconds timeout,
                                            std::size_t from) const {
  return wait([&](const json& j) { return j.value("type", "") == type; }, timeout, from);
}

std::optional<json> WsTestClient::request(json message, std::chrono::milliseconds timeout) {
  const std::int64_t id = ++next_id_;
  message["id"] = id;
  const std::size_t from = size();
  send(message);
  return wait(
      [id](const json& j) {
        const std::string t = j.value("type", "");
        return (t == "ack" || t == "error") && j.contains("id") && j["id"] == id;
      },
      timeout, from);
}

std::uint64_t WsTestClient::binary_count(int kind) const {
  std::lock_guard lock(impl_->mu);
  return kind >= 1 && kind <= 2 ? impl_->counts[kind] : 0;
}
std::vector<std::uint8_t> WsTestClient::latest_binary(int kind) const {
  std::lock_guard lock(impl_->mu);
  return kind >= 1 && kind <= 2 ? impl_->latest[kind] : std::vector<std::uint8_t>{};
}
bool WsTestClient::wait_binary(int kind, std::uint64_t n, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(impl_->mu);
  return impl_->cv.wait_for(lock, timeout, [&] {
    return impl_->is_closed || (kind >= 1 && kind <= 2 && impl_->counts[kind] >= n);
  }) && impl_->counts[kind] >= n;
}

bool WsTestClient::closed() const {
  std::lock_guard lock(impl_->mu);
  return impl_->is_closed;
}
int WsTestClient::close_code() const {
  std::lock_guard lock(impl_->mu);
  return impl_->code;
}
bool WsTestClient::wait_closed(std::chrono::milliseconds timeout) const {
  std::unique_lock lock(impl_->mu);
  return impl_->cv.wait_for(lock, timeout, [&] { return impl_->is_closed; });
}

}  // namespace grasplab::lab::testing
