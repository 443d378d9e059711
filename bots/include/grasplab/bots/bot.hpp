// A scripted participant. It speaks only the public protocol — HTTP API
// and /ws (docs/api.md, docs/protocol.md) — and sees only what a browser
// sees: camera frames, the segmented object clouds, events. Its task loop:
// choose a segmented object, plan a grasp from its cloud (geometric
// baseline planner), drag the gripper marker there in small smooth steps
// (pre-grasp above the object, approach, close, lift), answer the label
// prompt, carry the object to the highlighted section, release it, and
// repeat until the session ends. Profiles shape the data like a crowd.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/bots/endpoint.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::bots {

enum class Profile { kExpert, kAverage, kNovice };
std::string_view to_string(Profile p);
// "expert" | "average" | "novice"; error invalid_argument (field profile).
Result<Profile> parse_profile(std::string_view s);

// How a profile's hand moves. Lengths in m, angles in rad, times in s.
struct ProfileParams {
  double aim_sigma_xy = 0;    // grasp position error, horizontal (1 sigma)
  double aim_sigma_z = 0;     // grasp position error, vertical
  double aim_sigma_yaw = 0;   // closing-direction error about the vertical
  double speed = 0.25;        // marker drag speed (m/s)
  double hesitation_min = 0;  // pause before each phase, uniform min..max
  double hesitation_max = 0;
  double idle_probability = 0;  // chance per task of a long idle pause
  double idle_min = 0, idle_max = 0;
  int retries = 0;                  // further attempts on an object after a failed pickup
  int candidate_choices = 1;        // picks among this many best grasp candidates
  double label_error_rate = 0;      // wrong object name or typo
  double placement_error_rate = 0;  // releases outside the highlighted section on purpose
  double placement_sigma = 0;       // aim error over the section centre
};
ProfileParams profile_params(Profile p);

// Per-bot counters (what the load test and the crowd summary print).
struct BotCounters {
  int pickups_ok = 0, pickups_failed = 0;
  int placements_ok = 0, placements_failed = 0;
  int attempts = 0;     // closes on an object
  int unreachable = 0;  // candidates skipped because the ack said reachable:false
  int labels = 0, labels_mistaken = 0;
  int protocol_errors = 0;         // error replies and undecodable messages
  int rate_limited = 0, busy = 0;  // retried replies (counted apart from errors)
  int commands = 0;
  std::uint64_t frames = 0, clouds = 0, frames_dropped = 0, bytes_in = 0;
  std::vector<double> latency_ms;   // command -> first frame whose scene version shows it
  double session_seconds = 0;       // from session_start to the end
  double moving_seconds = 0;        // time the camera was streaming a changing scene
  std::uint64_t moving_frames = 0;  // frames received while moving
  std::int64_t score = 0;
  std::string end_reason;  // session_end reason, or why the bot stopped
  std::string completion_code;
  int close_code = 0;
  std::vector<std::string> error_samples;  // first few protocol errors, for the report
};

// What a bot does in its session.
enum class BotMode {
  kTasks,  // the participant's task loop (pick, label, place)
  kSweep,  // load test: keep the scene moving (gripper sweeps) with latency probes from rest
};

struct BotOptions {
  Endpoint endpoint;               // loopback server
  std::string link_token;          // a one-time participant link, or
  std::string username, password;  // an account to log in with
  std::int64_t study_id = 0;       // required with username (links carry their study)
  Profile profile = Profile::kAverage;
  double label_error_rate = -1;  // >= 0 overrides the profile's rate
  std::uint64_t seed = 1;
  BotMode mode = BotMode::kTasks;
  int camera_fps = 15;  // select_camera fps (1..30); 0 = watch no camera
  int camera_quality = 75;
  double max_session_s = 3600;    // leaves the session after this (wall), bounded anyway
  double max_queue_wait_s = 900;  // gives up waiting in the queue / for the slot
  // Task mode: finishes the session (POST /api/me/finish) after this many
  // grasp attempts (closed on an object) or four times as many task turns
  // (unreachable or unseen objects included), 0 = until the session ends. A
  // run bounded in attempts, not wall seconds, measures the same work on a
  // slow machine as on a fast one.
  int max_attempts = 0;
  // Optional: chooses the profile once the server assigned the condition
  // (a crowd run balances profiles within each condition).
  std::function<Profile(std::int64_t condition_id)> profile_for_condition;
  std::string name;                             // for log lines
  std::function<void(const std::string&)> log;  // optional, called from the bot's thread
  bool verbose = false;                         // log every step of the task loop (needs log)
  const std::atomic<bool>* stop = nullptr;      // optional: set to end the bot early
};

struct BotReport {
  Status status = ok_status();  // error when the bot could not take part at all
  std::string name;
  Profile profile = Profile::kAverage;
  std::int64_t study_id = 0, session_id = 0, condition_id = 0, environment_id = 0;
  std::string feedback;
  double queue_wait_s = 0;
  BotCounters counters;
};

// Runs one bot to the end of its session (or max_session_s, or stop).
// Blocking; thread-safe between bots (each uses its own connections).
BotReport run_bot(const BotOptions& options);

}  // namespace grasplab::bots
