#include "cli_learn.hpp"

#include <cstdio>

namespace grasplab::cli {

int run_learn_command(int, char**) {
  std::fprintf(stderr, "grasplab learn: not available in this build yet\n");
  return 2;
}

}  // namespace grasplab::cli
