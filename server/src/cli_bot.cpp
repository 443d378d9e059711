#include "cli_bot.hpp"

#include <cstdio>

namespace grasplab::cli {

int run_bot_command(int, char**) {
  std::fprintf(stderr, "grasplab bot: not available in this build yet\n");
  return 2;
}
int run_crowd_command(int, char**) {
  std::fprintf(stderr, "grasplab crowd: not available in this build yet\n");
  return 2;
}
int run_loadtest_command(int, char**) {
  std::fprintf(stderr, "grasplab loadtest: not available in this build yet\n");
  return 2;
}

}  // namespace grasplab::cli
