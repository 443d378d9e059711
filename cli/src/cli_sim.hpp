// `grasplab sim ...`: look at the simulated lab without a server.
#pragma once

namespace grasplab::cli {

// argv[0] is "sim". Returns the process exit code.
int run_sim_command(int argc, char** argv);

}  // namespace grasplab::cli
