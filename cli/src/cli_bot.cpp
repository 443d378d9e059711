// `grasplab bot|crowd|loadtest`: the command lines live in bots/ (cli.hpp)
// so that bench/bots/bench_load runs the same code.
#include "cli_bot.hpp"

#include "grasplab/bots/cli.hpp"

namespace grasplab::cli {

int run_bot_command(int argc, char** argv) {
  return bots::bot_main(argc, argv);
}
int run_crowd_command(int argc, char** argv) {
  return bots::crowd_main(argc, argv);
}
int run_loadtest_command(int argc, char** argv) {
  return bots::loadtest_main(argc, argv);
}

}  // namespace grasplab::cli
