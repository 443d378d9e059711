// A simulated user study through the public API: a researcher account
// creates (or reuses) a study that allows anonymous participants, makes
// sure there are environments, creates one-time links, and P bots of mixed
// profiles take part (walk-in queue, balanced conditions by the server).
// The database it leaves is ordinary study data for the learning core and
// the researcher pages. Summary per condition (the paper's Fig. 9
// measures) and per profile.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "grasplab/bots/bot.hpp"
#include "grasplab/bots/endpoint.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::bots {

struct CrowdOptions {
  Endpoint endpoint;
  std::string researcher_username, researcher_password;
  std::int64_t study_id = 0;  // 0: create a study named study_name
  std::string study_name = "crowd run";
  double session_length_s = 300;  // new study: 60..86400
  int participants = 6;           // 1..1000
  int concurrency = 0;            // bots at once; 0 = as many as environments
  int environments = 0;           // create environments until at least this many; 0 = keep
  std::vector<Profile> profiles = {Profile::kExpert, Profile::kAverage, Profile::kNovice};
  double label_error_rate = -1;  // >= 0 overrides every profile's rate
  std::uint64_t seed = 1;
  int camera_fps = 15;
  double max_minutes = 120;  // hard bound for the whole run
  // Each bot finishes its session after this many grasp attempts (0 = it
  // works until the session length is over): the run's outcome then does
  // not depend on how fast the machine is.
  int attempts_per_bot = 0;
  std::function<void(const std::string&)> log;
  bool verbose = false;  // every bot logs every step
};

struct ConditionSummary {
  std::int64_t condition_id = 0;
  std::string name, feedback;
  int participants = 0;  // sessions in this condition (server)
  int successful_pickups = 0, failed_pickups = 0;
  int successful_placements = 0, failed_placements = 0;
  double correct_placement_rate = 0;  // placements inside the highlighted section / all
  double mean_score = 0;
};

struct ProfileSummary {
  Profile profile = Profile::kAverage;
  int bots = 0;
  int pickups_ok = 0, pickups_failed = 0, attempts = 0;
  int placements_ok = 0, placements_failed = 0;
  int labels = 0, labels_mistaken = 0;
  double bot_hours = 0;
  double success_rate() const {
    return pickups_ok + pickups_failed ? double(pickups_ok) / (pickups_ok + pickups_failed) : 0;
  }
  double demos_per_bot_hour() const { return bot_hours > 0 ? pickups_ok / bot_hours : 0; }
};

struct CrowdReport {
  std::int64_t study_id = 0;
  std::vector<BotReport> bots;
  std::vector<ConditionSummary> conditions;
  std::vector<ProfileSummary> profiles;
  std::vector<std::pair<std::int64_t, int>> assignments;  // condition id, participants
  int demonstrations = 0, labelled_demonstrations = 0;    // stored by the server
  int protocol_errors = 0;
  double wall_seconds = 0;
  // The summary as printable text (tables per condition and per profile).
  std::string text() const;
};

// Runs the study to the end of every bot's session (bounded by
// max_minutes). Errors: invalid_argument (options), the API's errors for
// the researcher's calls (invalid_credentials, forbidden, ...).
Result<CrowdReport> run_crowd(const CrowdOptions& options);

}  // namespace grasplab::bots
