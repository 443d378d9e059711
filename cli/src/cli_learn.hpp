// `grasplab learn ...`: the learning core on a database (models, merge tree,
// recognition, grasp training, evaluation reports).
#pragma once

namespace grasplab::cli {

// argv[0] is "learn". Returns the process exit code.
int run_learn_command(int argc, char** argv);

}  // namespace grasplab::cli
