#include "cli_sim.hpp"

#include <cstdio>

namespace grasplab::cli {

int run_sim_command(int, char**) {
  std::fprintf(stderr, "grasplab sim: not built yet\n");
  return 2;
}

}  // namespace grasplab::cli
