// The command lines of `grasplab bot`, `grasplab crowd` and `grasplab
// loadtest` (and the bench_load program). argv[0] is the command name.
// Each returns the process exit code: 0 success, 1 the run failed, 2 usage.
#pragma once

namespace grasplab::bots {

int bot_main(int argc, char** argv);
int crowd_main(int argc, char** argv);
int loadtest_main(int argc, char** argv);

}  // namespace grasplab::bots
