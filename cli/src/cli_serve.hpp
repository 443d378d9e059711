// `grasplab serve ...` and `grasplab admin ...` subcommands.
#pragma once

#include <functional>
#include <memory>

#include "grasplab/core/result.hpp"

namespace grasplab::server {
struct ServeConfig;
class App;
class HttpServer;
}  // namespace grasplab::server

namespace grasplab::cli {

// Attaches the live lab (server/lab) to the App and the HTTP server before
// it starts; the handle keeps it alive and is released after the server
// stopped. The executable passes lab::attach_live_lab; this library does
// not depend on the simulator.
using LiveAttach = std::function<Result<std::shared_ptr<void>>(server::App&, server::HttpServer&,
                                                               const server::ServeConfig&)>;

// argv[0] is "serve". Runs until SIGINT/SIGTERM. Returns the exit code.
int run_serve_command(int argc, char** argv, const LiveAttach& attach = {});
// argv[0] is "admin". Returns the exit code.
int run_admin_command(int argc, char** argv);

}  // namespace grasplab::cli
