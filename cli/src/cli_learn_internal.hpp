// Shared pieces of the `grasplab learn` command files (cli_learn.cpp: the
// pipeline subcommands; cli_learn_data.cpp: register, recognise, import,
// export-models on files). Internal to the command line.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"

namespace grasplab::storage {
class Store;
}

namespace grasplab::cli::learn {

struct Sub {
  const char* name;
  const char* summary;
  const char* flags;  // help text
  std::set<std::string> value_flags;
  std::set<std::string> switches;
  std::set<std::string> repeatable = {};  // value flags that may be given more than once
  std::size_t max_positional = 0;         // plain arguments (file names) accepted
};

struct Args {
  const Sub* sub = nullptr;
  std::map<std::string, std::string> values;            // last value of each value flag
  std::map<std::string, std::vector<std::string>> all;  // every value of a repeatable flag
  std::set<std::string> switches;
  std::vector<std::string> positional;
  bool has(const std::string& k) const { return values.count(k) || switches.count(k); }
};

// Parses flag `flag` as a number in [lo, hi] into out (unchanged when the
// flag is absent); prints the error naming the flag and returns false.
bool number(const Args& a, const std::string& flag, double lo, double hi, double& out);
bool whole_number(const Args& a, const std::string& flag, double lo, double hi, double& out);

template <typename T>
bool integer(const Args& a, const std::string& flag, double lo, double hi, T& out) {
  double v = static_cast<double>(out);
  if (!whole_number(a, flag, lo, hi, v)) return false;
  out = static_cast<T>(v);
  return true;
}

std::int64_t now_ms();

// Opens --db; an existing file unless create is allowed. On failure prints
// the error, sets code (2) and returns null.
std::unique_ptr<storage::Store> open_db(const Args& a, bool create, int& code);

// Prints "grasplab learn <sub>: <error>" and returns 1.
int fail(const Args& a, const Error& e);

// Reads a whole file of at most max_bytes; errors name the file
// ("not_found", "out_of_range", "io_error").
Result<std::string> read_file(const std::string& path, std::size_t max_bytes);

// The data subcommands (cli_learn_data.cpp).
int cmd_register(const Args& a);
int cmd_recognise(const Args& a);
int cmd_import(const Args& a);
int cmd_export_models(const Args& a);

}  // namespace grasplab::cli::learn
