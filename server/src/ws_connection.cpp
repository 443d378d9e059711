// WebSocket connections (see ws_connection.hpp). The one translation unit
// that instantiates Beast's websocket stream (plain and TLS).
#include "ws_connection.hpp"

#include <chrono>
#include <deque>
#include <optional>
#include <vector>

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>

namespace grasplab::server::detail {
namespace {

namespace websocket = beast::websocket;

// One open WebSocket (plain or TLS). Lives on the strand of the HTTP
// connection it took over; kept alive by its pending operations and by
// callers of the channel methods. Writes one message at a time: queued text
// first (never dropped), then whatever binary message the handler says is
// newest (latest-wins pull), then a requested close.
template <class NextLayer>
class WsConnection : public WsUpgrade<NextLayer>,
                     public std::enable_shared_from_this<WsConnection<NextLayer>> {
 public:
  WsConnection(std::shared_ptr<Shared> shared, std::string remote, net::any_io_executor ex)
      : shared_(std::move(shared)), remote_(std::move(remote)), ex_(std::move(ex)), timer_(ex_) {}

  ~WsConnection() override {
    notify_closed();
    if (counted_) {
      shared_->connections--;
      shared_->websockets--;
      shared_->set_connections_gauge();
      shared_->set_websockets_gauge();
    }
  }

  void send_text(std::string message) override {
    net::dispatch(ex_, [self = this->shared_from_this(), m = std::move(message)]() mutable {
      self->queue_text(std::move(m));
    });
  }
  void wake() override {
    if (wake_pending_.exchange(true)) return;  // one wake in flight is enough
    net::post(ex_, [self = this->shared_from_this()] {
      self->wake_pending_ = false;
      self->do_write();
    });
  }
  void close(int code, std::string reason) override {
    if (reason.size() > 120) reason.resize(120);
    net::dispatch(ex_, [self = this->shared_from_this(), code, r = std::move(reason)]() mutable {
      if (self->close_code_ == 0) {
        self->close_code_ = code;
        self->close_reason_ = std::move(r);
      }
      self->do_write();
    });
  }
  const std::string& remote() const override { return remote_; }

  // On the strand: takes over the HTTP connection's stream and answers the
  // upgrade request.
  void accept(NextLayer&& stream, http::request<http::string_body> req,
              std::shared_ptr<WsHandler> handler) override {
    handler_ = std::move(handler);
    ws_.emplace(std::move(stream));
    counted_ = true;
    shared_->connections++;
    shared_->websockets++;
    shared_->set_connections_gauge();
    shared_->set_websockets_gauge();
    beast::get_lowest_layer(*ws_).expires_never();  // the websocket has its own timeouts
    websocket::stream_base::timeout t{};
    t.handshake_timeout = std::chrono::seconds(10);
    t.idle_timeout = std::chrono::milliseconds(shared_->opt.ws_idle_timeout_ms);
    t.keep_alive_pings = true;
    ws_->set_option(t);
    ws_->set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, "grasplab"); }));
    // The message limit is ours (on_read), not Beast's: when Beast fails a
    // read with message_too_big it sends the 1009 close and tears the socket
    // down after one 2 KB read (Boost 1.74's teardown stops at the first
    // read), so the rest of the client's message still in the socket makes
    // the kernel answer with an RST that can overtake the close frame — the
    // client then sees no close code. Closing ourselves runs the normal
    // closing handshake, which reads and discards up to the peer's close.
    ws_->read_message_max(0);
    ws_->async_accept(
        req, beast::bind_front_handler(&WsConnection::on_accept, this->shared_from_this()));
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) {
      fail(*shared_, ec, "ws_accept");
      return finish();
    }
    accepted_ = true;
    do_read();
    do_write();
  }

  // Reads a message in pieces of at most kReadChunk bytes, so no more than
  // the message limit plus one piece is ever buffered.
  static constexpr std::size_t kReadChunk = 16 * 1024;
  void do_read() {
    reading_ = true;
    ws_->async_read_some(
        read_buffer_, kReadChunk,
        beast::bind_front_handler(&WsConnection::on_read, this->shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    reading_ = false;
    if (ec) {
      if (ec != websocket::error::closed) fail(*shared_, ec, "ws_read");
      return finish();
    }
    if (read_buffer_.size() > shared_->opt.ws_max_message_bytes) {
      // over the limit: 1009 and a normal close; nothing more is read here
      shared_->count_error("ws_message_too_big");
      read_buffer_.clear();
      read_buffer_.shrink_to_fit();
      if (close_code_ == 0) {
        close_code_ = 1009;
        close_reason_ =
            "message over " + std::to_string(shared_->opt.ws_max_message_bytes) + " bytes";
      }
      return do_write();  // queued text, then the close frame
    }
    if (!ws_->is_message_done()) return do_read();
    const std::size_t bytes = read_buffer_.size();
    try {
      if (ws_->got_text()) {
        const auto data = read_buffer_.cdata();
        handler_->on_text(std::string_view(static_cast<const char*>(data.data()), data.size()));
      } else {
        handler_->on_binary(bytes);
      }
    } catch (...) {
      shared_->count_error("ws_handler_exception");
    }
    read_buffer_.consume(read_buffer_.size());
    if (!finished_) do_read();
  }

  void queue_text(std::string message) {
    if (finished_ || close_code_ != 0) return;
    text_bytes_ += message.size();
    if (text_bytes_ > shared_->opt.ws_max_text_backlog_bytes) {
      // the client stopped reading: memory stays bounded, the client must reconnect
      shared_->count_error("ws_backlog_overflow");
      return hard_close();
    }
    texts_.push_back(std::move(message));
    do_write();
  }

  void do_write() {
    if (!accepted_ || writing_ || finished_) return;
    if (!texts_.empty()) {
      current_text_ = std::move(texts_.front());
      texts_.pop_front();
      text_bytes_ -= current_text_.size();
      ws_->text(true);
      start_write(net::buffer(current_text_));
      return;
    }
    if (close_code_ != 0) {
      if (close_sent_) return;
      close_sent_ = true;
      writing_ = true;
      arm_write_timer();
      ws_->async_close(
          websocket::close_reason(static_cast<websocket::close_code>(close_code_), close_reason_),
          beast::bind_front_handler(&WsConnection::on_closed, this->shared_from_this()));
      return;
    }
    std::shared_ptr<const std::vector<std::uint8_t>> next;
    try {
      next = handler_->next_binary();
    } catch (...) {
      shared_->count_error("ws_handler_exception");
    }
    if (next) {
      current_binary_ = std::move(next);
      binary_started_ = std::chrono::steady_clock::now();
      ws_->binary(true);
      start_write(net::buffer(*current_binary_));
    }
  }

  void start_write(net::const_buffer buffer) {
    writing_ = true;
    arm_write_timer();
    ws_->async_write(buffer,
                     beast::bind_front_handler(&WsConnection::on_write, this->shared_from_this()));
  }

  void arm_write_timer() {
    timer_.expires_after(std::chrono::milliseconds(shared_->opt.ws_write_timeout_ms));
    timer_.async_wait([weak = this->weak_from_this()](beast::error_code ec) {
      if (ec) return;  // cancelled: the write completed
      if (auto self = weak.lock()) {
        self->shared_->count_error("ws_write_timeout");
        self->hard_close();
      }
    });
  }

  void on_write(beast::error_code ec, std::size_t) {
    writing_ = false;
    timer_.cancel();
    if (current_binary_ && !ec) {
      const std::chrono::duration<double, std::milli> took =
          std::chrono::steady_clock::now() - binary_started_;
      try {
        handler_->on_binary_written(current_binary_->size(), took.count());
      } catch (...) {
        shared_->count_error("ws_handler_exception");
      }
    }
    current_binary_.reset();
    current_text_.clear();
    if (ec == websocket::error::closed || ec == net::error::operation_aborted) {
      // The read side is closing the stream (a close frame came in, or a
      // message over the limit: Beast sends the 1009 close itself and then
      // drains and tears the socket down). Closing the socket here would cut
      // that short: the peer could get an RST before the close frame, see no
      // close code, and lose what it had not read. The pending read finishes
      // the connection (or, when reading stopped, this does).
      if (!reading_) finish();
      return;
    }
    if (ec) {
      fail(*shared_, ec, "ws_write");
      return hard_close();
    }
    do_write();
  }

  void on_closed(beast::error_code ec) {
    writing_ = false;
    timer_.cancel();
    if (ec) fail(*shared_, ec, "ws_close");
    // a pending read completes with `closed` and finishes the connection;
    // without one (a message over the limit stopped reading) finish here
    if (!reading_) finish();
  }

  void hard_close() {
    if (ws_) {
      beast::error_code ignored;
      beast::get_lowest_layer(*ws_).socket().close(ignored);
    }
    finish();
  }

  void finish() {
    if (finished_) return;
    finished_ = true;
    timer_.cancel();
    texts_.clear();
    text_bytes_ = 0;
    notify_closed();
  }

  void notify_closed() {
    if (handler_ && !closed_notified_) {
      closed_notified_ = true;
      try {
        handler_->on_close();
      } catch (...) {
      }
    }
  }

  std::shared_ptr<Shared> shared_;
  std::string remote_;
  net::any_io_executor ex_;
  net::steady_timer timer_;
  std::optional<websocket::stream<NextLayer>> ws_;
  std::shared_ptr<WsHandler> handler_;
  beast::flat_buffer read_buffer_;
  std::deque<std::string> texts_;
  std::size_t text_bytes_ = 0;
  std::string current_text_;
  std::shared_ptr<const std::vector<std::uint8_t>> current_binary_;
  std::chrono::steady_clock::time_point binary_started_{};
  std::atomic<bool> wake_pending_{false};
  int close_code_ = 0;
  std::string close_reason_;
  bool accepted_ = false, writing_ = false, reading_ = false, close_sent_ = false,
       finished_ = false;
  bool counted_ = false, closed_notified_ = false;
};

}  // namespace

std::shared_ptr<WsUpgrade<PlainStream>> make_ws_connection(std::shared_ptr<Shared> shared,
                                                           std::string remote,
                                                           net::any_io_executor executor,
                                                           const PlainStream*) {
  return std::make_shared<WsConnection<PlainStream>>(std::move(shared), std::move(remote),
                                                     std::move(executor));
}

std::shared_ptr<WsUpgrade<TlsStream>> make_ws_connection(std::shared_ptr<Shared> shared,
                                                         std::string remote,
                                                         net::any_io_executor executor,
                                                         const TlsStream*) {
  return std::make_shared<WsConnection<TlsStream>>(std::move(shared), std::move(remote),
                                                   std::move(executor));
}

}  // namespace grasplab::server::detail
