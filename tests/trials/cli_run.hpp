// Runs a `grasplab` subcommand in-process (argv[0] = the subcommand name,
// as main.cpp passes it) and captures its exit code, stdout and stderr.
#pragma once

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace grasplab::testing {

struct CliRun {
  int code = 0;
  std::string out, err;
};

// command: e.g. "learn"; run: the subcommand's entry, int(int argc, char** argv)
template <class Run>
CliRun run_cli(const char* command, std::vector<std::string> args, Run run) {
  args.insert(args.begin(), command);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  CliRun r;
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  r.code = run(static_cast<int>(args.size()), argv.data());
  r.err = ::testing::internal::GetCapturedStderr();
  r.out = ::testing::internal::GetCapturedStdout();
  return r;
}

}  // namespace grasplab::testing
