// LabHost: a whole grasplab server in this process (lab::LabServer on an
// ephemeral loopback port) for `grasplab crowd --db`, the load test and the
// tests, with a researcher account the scripts sign in with. Available
// when the build has the live lab (GRASPLAB_BOTS_WITH_LAB).
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "grasplab/bots/endpoint.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::bots {

struct LabHostOptions {
  std::string db_path;     // empty: a fresh database in a new temp directory (removed at the end)
  double sim_speed = 1.0;  // simulated s per wall s, 0..50 (0 = as fast as the CPU allows)
  bool db_sync_full = false;
  std::int64_t time_remaining_interval_ms = 30'000;
  std::function<void(const std::string&)> log;  // server log lines; null = discarded
};

class LabHost {
 public:
  // Creates a researcher account (random name suffix and password, cheap
  // KDF) in the database, then starts the server. Errors: the storage's
  // and the server's (io_error, invalid_argument with field).
  static Result<std::unique_ptr<LabHost>> start(LabHostOptions options);
  ~LabHost();  // stops the server; removes a temp directory it made

  Endpoint endpoint() const;
  const std::string& researcher_username() const { return username_; }
  const std::string& researcher_password() const { return password_; }
  const std::string& db_path() const { return db_path_; }

  // Since the previous call: where the response frames' time went on the
  // server (live::ResponseTiming percentiles), as an indented report line;
  // empty when there was none.
  std::string server_note();

  struct Impl;

 private:
  LabHost() = default;
  std::unique_ptr<Impl> impl_;
  std::string username_, password_, db_path_, temp_dir_;
};

}  // namespace grasplab::bots
