// The grasplab binary: one executable, subcommands.
#include <cstdio>
#include <cstring>
#include <string>

#include "cli_serve.hpp"
#include "cli_sim.hpp"

namespace {

void print_usage(std::FILE* out) {
  std::fprintf(out,
               "usage: grasplab <command> [options]\n"
               "\n"
               "commands:\n"
               "  serve     run the lab server (HTTP API, web pages, accounts, studies)\n"
               "  admin     admin tasks: 'grasplab admin create-user --db FILE --email ...'\n"
               "  sim       look at the simulated lab (snapshot, grasp) without a server\n"
               "  help      this text; 'grasplab <command> --help' for a command\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0 ||
      std::strcmp(argv[1], "help") == 0) {
    print_usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  if (command == "serve") return grasplab::cli::run_serve_command(argc - 1, argv + 1);
  if (command == "admin") return grasplab::cli::run_admin_command(argc - 1, argv + 1);
  if (command == "sim") return grasplab::cli::run_sim_command(argc - 1, argv + 1);
  std::fprintf(stderr, "grasplab: unknown command '%s'\n\n", command.c_str());
  print_usage(stderr);
  return 2;
}
