// bench_load [grasplab loadtest options]: the load table of issue 6 and the
// streaming benchmark of issue 4 (S = 1, 2, 4, 8, 16 bots each watching the
// head camera at 30 fps). Prints figures; never pass/fail.
#include "grasplab/bots/cli.hpp"

int main(int argc, char** argv) {
  return grasplab::bots::loadtest_main(argc, argv);
}
