// `grasplab serve ...` and `grasplab admin ...` subcommands.
#pragma once

namespace grasplab::cli {

// argv[0] is "serve". Runs until SIGINT/SIGTERM. Returns the exit code.
int run_serve_command(int argc, char** argv);
// argv[0] is "admin". Returns the exit code.
int run_admin_command(int argc, char** argv);

}  // namespace grasplab::cli
