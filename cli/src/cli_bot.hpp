// `grasplab bot|crowd|loadtest ...`: scripted participants that speak only
// the public HTTP + WebSocket protocol.
#pragma once

namespace grasplab::cli {

// argv[0] is the command name. Each returns the process exit code.
int run_bot_command(int argc, char** argv);
int run_crowd_command(int argc, char** argv);
int run_loadtest_command(int argc, char** argv);

}  // namespace grasplab::cli
