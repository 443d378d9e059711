#include "grasplab/lab/lab_server.hpp"

#include "grasplab/server/app.hpp"
#include "grasplab/server/http_server.hpp"

namespace grasplab::lab {

struct LabServer::Impl {
  std::unique_ptr<server::App> app;
  std::unique_ptr<server::HttpServer> http;
  std::shared_ptr<LiveLab> live;
  std::string address;
  std::uint16_t port = 0;
  bool stopped = false;
};

LabServer::LabServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LabServer::~LabServer() {
  stop();
}

Result<std::unique_ptr<LabServer>> LabServer::start(LabServerOptions options) {
  auto quiet = [](const std::string&) {};
  auto impl = std::make_unique<Impl>();
  server::AppConfig ac;
  ac.db_path = options.db_path;
  ac.web_root = options.web_root;
  ac.kdf = options.kdf;
  ac.clock = options.clock;
  ac.db_sync_full = options.db_sync_full;
  ac.db_connections = std::max(4, options.handler_threads);
  ac.log = options.log ? options.log : quiet;
  auto app = server::App::create(ac);
  if (!app) return app.error();
  impl->app = std::move(*app);

  server::HttpServerOptions ho;
  ho.address = options.address;
  ho.port = options.port;
  ho.io_threads = options.io_threads;
  ho.upload_paths = server::App::upload_paths();
  // handlers waiting for password hashing never take the whole pool
  ho.handler_threads = std::max(options.handler_threads, server::hashing_handler_threads(ac) + 2);
  ho.log = options.log ? options.log : quiet;
  server::App* raw = impl->app.get();
  impl->http = std::make_unique<server::HttpServer>(
      ho, [raw](const server::HttpRequest& r) { return raw->handle(r); }, &raw->metrics());

  LiveLabOptions lo;
  lo.db_path = options.db_path;
  lo.sim_speed = options.sim_speed;
  lo.manual_stepping = options.manual_stepping;
  lo.clock = options.clock;
  lo.db_sync_full = options.db_sync_full;
  lo.time_remaining_interval_ms = options.time_remaining_interval_ms;
  lo.max_spectators = options.max_spectators;
  lo.log = options.log ? options.log : quiet;
  auto live = attach_live_lab(*impl->app, *impl->http, lo);
  if (!live) return live.error();
  impl->live = std::move(*live);

  auto port = impl->http->start();
  if (!port) return port.error();
  impl->port = *port;
  impl->address = options.address;
  return std::unique_ptr<LabServer>(new LabServer(std::move(impl)));
}

std::uint16_t LabServer::port() const {
  return impl_->port;
}
std::string LabServer::base_url() const {
  return "http://" + impl_->address + ":" + std::to_string(impl_->port);
}
server::App& LabServer::app() {
  return *impl_->app;
}
LiveLab& LabServer::live() {
  return *impl_->live;
}

void LabServer::stop() {
  if (impl_->stopped) return;
  impl_->stopped = true;
  // The live lab goes first, while the I/O threads still run: it closes its
  // sockets, detaches its handlers and joins the worker threads. Only then may
  // the HTTP server destroy its io_context — a worker that sent a frame to a
  // connection whose io_context was already gone was a use-after-free.
  // Upgrades that arrive in between are refused ("the server is stopping").
  impl_->live->stop();
  impl_->http->stop();
  impl_->live.reset();
  impl_->http.reset();
}

}  // namespace grasplab::lab
