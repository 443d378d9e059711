// `grasplab objects ...`: the object library of a database (add, list,
// show, remove) for scripts; the server's /api/objects routes do the same
// for the web pages.
#pragma once

namespace grasplab::cli {

// argv[0] is "objects". Returns the process exit code.
int run_objects_command(int argc, char** argv);

}  // namespace grasplab::cli
