// The grasplab binary: one executable, subcommands.
//
// The wiring parts (GRASPLAB_PARTS: lab, trials, bots) are optional;
// cli/CMakeLists.txt defines GRASPLAB_WITH_LAB / _TRIALS / _BOTS for the
// parts it builds. Without the live lab `serve` runs the HTTP server alone;
// a subcommand whose part is not built says so (exit code 2).
#include <cstdio>
#include <cstring>
#include <string>

#include "cli_serve.hpp"
#include "cli_sim.hpp"
#include "grasplab/server/config.hpp"
#ifdef GRASPLAB_WITH_BOTS
#include "cli_bot.hpp"
#endif
#ifdef GRASPLAB_WITH_TRIALS
#include "cli_learn.hpp"
#include "cli_objects.hpp"
#endif
#ifdef GRASPLAB_WITH_LAB
#include "grasplab/lab/live_lab.hpp"
#endif

namespace {

void print_usage(std::FILE* out) {
  std::fprintf(out,
               "usage: grasplab <command> [options]\n"
               "\n"
               "commands:\n"
               "  serve     run the lab server (HTTP API, web pages, accounts, studies)\n"
               "  admin     admin tasks: 'grasplab admin create-user --db FILE --email ...'\n"
               "  sim       look at the simulated lab (snapshot, grasp) without a server\n"
               "  learn     learning core on a database: models, merge tree, recognition,\n"
               "            grasp training, evaluation reports\n"
               "  objects   the object library of a database: add, list, show, remove\n"
               "  bot       scripted participants against a running server\n"
               "  crowd     a whole simulated user study through a server\n"
               "  loadtest  concurrent bots, slow and hostile clients; prints a load table\n"
               "  help      this text; 'grasplab <command> --help' for a command\n");
}

// A subcommand of a part this build leaves out.
[[maybe_unused]] int not_built(const std::string& command, const char* part) {
  std::fprintf(stderr,
               "grasplab: '%s' is not part of this build (configure with %s in "
               "-DGRASPLAB_PARTS)\n",
               command.c_str(), part);
  return 2;
}

#ifdef GRASPLAB_WITH_LAB
// `serve` runs the live lab: one environment worker per environment, /ws.
grasplab::Result<std::shared_ptr<void>> attach_live(grasplab::server::App& app,
                                                    grasplab::server::HttpServer& http,
                                                    const grasplab::server::ServeConfig& cfg) {
  grasplab::lab::LiveLabOptions options;
  options.db_path = cfg.app.db_path;
  options.sim_speed = cfg.sim_speed;
  options.stream_adapt = cfg.stream_adapt;
  options.stream_limits.min_fps = cfg.stream_min_fps;
  options.stream_limits.max_fps = cfg.stream_max_fps;
  options.stream_limits.min_quality = cfg.stream_min_quality;
  options.stream_limits.max_quality = cfg.stream_max_quality;
  options.db_sync_full = cfg.app.db_sync_full;
  options.log = cfg.app.log;
  auto lab = grasplab::lab::attach_live_lab(app, http, std::move(options));
  if (!lab) return lab.error();
  return std::shared_ptr<void>(std::move(*lab));
}
#endif

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0 ||
      std::strcmp(argv[1], "help") == 0) {
    print_usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
#ifdef GRASPLAB_WITH_LAB
  if (command == "serve") return grasplab::cli::run_serve_command(argc - 1, argv + 1, attach_live);
#else
  if (command == "serve") {
    std::fprintf(stderr,
                 "grasplab serve: no live lab in this build (lab is not in "
                 "GRASPLAB_PARTS): HTTP only, no /ws sessions\n");
    return grasplab::cli::run_serve_command(argc - 1, argv + 1);
  }
#endif
  if (command == "admin") return grasplab::cli::run_admin_command(argc - 1, argv + 1);
  if (command == "sim") return grasplab::cli::run_sim_command(argc - 1, argv + 1);
#ifdef GRASPLAB_WITH_TRIALS
  if (command == "learn") return grasplab::cli::run_learn_command(argc - 1, argv + 1);
  if (command == "objects") return grasplab::cli::run_objects_command(argc - 1, argv + 1);
#else
  if (command == "learn" || command == "objects") return not_built(command, "trials");
#endif
#ifdef GRASPLAB_WITH_BOTS
  if (command == "bot") return grasplab::cli::run_bot_command(argc - 1, argv + 1);
  if (command == "crowd") return grasplab::cli::run_crowd_command(argc - 1, argv + 1);
  if (command == "loadtest") return grasplab::cli::run_loadtest_command(argc - 1, argv + 1);
#else
  if (command == "bot" || command == "crowd" || command == "loadtest")
    return not_built(command, "bots");
#endif
  std::fprintf(stderr, "grasplab: unknown command '%s'\n\n", command.c_str());
  print_usage(stderr);
  return 2;
}
