// WebSocket connections of the HTTP server (internal): the Beast websocket
// stream lives only in ws_connection.cpp, compiled apart from the HTTP
// sessions. The HTTP session creates one before the endpoint decides and
// hands its stream over when the upgrade is accepted.
#pragma once

#include <memory>
#include <string>

#include "http_shared.hpp"

namespace grasplab::server::detail {

using PlainStream = beast::tcp_stream;
using TlsStream = beast::ssl_stream<beast::tcp_stream>;

template <class Stream>
class WsUpgrade : public WsChannel {
 public:
  // On the connection's strand: takes over the stream and answers the
  // upgrade request; from then on the handler is called on that strand.
  virtual void accept(Stream&& stream, http::request<http::string_body> request,
                      std::shared_ptr<WsHandler> handler) = 0;
};

// The last argument only selects the stream type.
std::shared_ptr<WsUpgrade<PlainStream>> make_ws_connection(std::shared_ptr<Shared> shared,
                                                           std::string remote,
                                                           net::any_io_executor executor,
                                                           const PlainStream*);
std::shared_ptr<WsUpgrade<TlsStream>> make_ws_connection(std::shared_ptr<Shared> shared,
                                                         std::string remote,
                                                         net::any_io_executor executor,
                                                         const TlsStream*);

}  // namespace grasplab::server::detail
