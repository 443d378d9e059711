// The study rules of the paper's §4.1-4.2 in one place: scoring, feedback
// phrases (Table 1, verbatim), idle timers and the task loop
// (pickup -> label -> highlighted placement section -> placement result).
//
// Pure logic, single-threaded: the environment worker feeds it simulator
// events and participant activity and sends the StudyEvents it returns to
// the participant. Time comes from an injectable Clock (milliseconds, UTC).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/clock.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/sim/events.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::live {

using storage::FeedbackLevel;  // none / score / full (paper §4.2 conditions)

// Points (score and full conditions only; "none" has no score at all).
inline constexpr int kPickupPoints = 100;        // successful pickup
inline constexpr int kPlacementPoints = 50;      // placed inside the highlighted section
inline constexpr int kFailedPickupPoints = -10;  // each failed pickup

// Idle thresholds since the participant's last command (ms).
inline constexpr std::int64_t kIdleFirstMs = 20'000;
inline constexpr std::int64_t kIdleSecondMs = 30'000;

inline constexpr int kTableSections = 6;  // sections 0..5 (sim/table.hpp)

// Table 1 of the paper, exactly.
inline constexpr std::array<std::string_view, 6> kSuccessPhrases = {
    "Nice job!", "Way to go!", "Great job!", "Keep it up!", "Nice work!", "Nicely done!"};
inline constexpr std::array<std::string_view, 5> kFailurePhrases = {
    "Give it another try!", "Nice try!", "Keep at it!", "You can do this!", "Never give up!"};
inline constexpr std::array<std::string_view, 2> kIdleFirstPhrases = {
    "Let's get some objects!", "Take your time to figure it out..."};
inline constexpr std::string_view kIdleSecondPhrase =
    "If you are confused, try clicking on the Show/Hide Instructions button below...";
inline constexpr std::string_view kOffTablePhrase =
    "You're holding an object off of the table edge";

enum class StudyEventType {
  kPickupSucceeded,     // object, demonstration_id (set by the caller)
  kPickupFailed,        // arm
  kLabelRequested,      // object
  kPlacementTarget,     // object, section 0..5
  kPlacementSucceeded,  // object, section (where it rested)
  kPlacementFailed,     // object, section (-1 off the table)
  kScore,               // score (total), delta
  kFeedback,            // text, kind "success" | "failure" | "idle" | "off_table"
  kIdle,                // idle_ms (20'000 or 30'000)
  kOffTableWarning,     // active true (held beyond the edge) / false (back over the table)
};
std::string_view to_string(StudyEventType t);  // protocol event type, e.g. "placement_target"

struct StudyEvent {
  StudyEventType type = StudyEventType::kScore;
  std::string object;        // object name where relevant
  std::string arm;           // "left" | "right" for pickup events
  int section = -1;          // placement target / rest section, -1 off the table
  std::int64_t score = 0;    // kScore: total after the change
  int delta = 0;             // kScore: change
  std::string text;          // kFeedback
  std::string kind;          // kFeedback
  std::int64_t idle_ms = 0;  // kIdle
  bool active = false;       // kOffTableWarning
};

// Paper Fig. 9 measures, kept in every condition.
struct StudyMeasures {
  std::int64_t successful_pickups = 0;
  std::int64_t failed_pickups = 0;
  std::int64_t successful_placements = 0;
  std::int64_t failed_placements = 0;
  // successful / (successful + failed placements); 0 when none yet.
  double correct_placement_rate() const;
};

enum class TaskPhase {
  kPickup,  // waiting for a successful pickup
  kLabel,   // label requested for `task_object()`
  kPlace,   // `placement_target()` highlighted, waiting for the object to rest
};

class StudyRules {
 public:
  // clock must outlive the rules; seed drives phrase and section choice.
  StudyRules(FeedbackLevel level, const Clock& clock, std::uint64_t seed);

  FeedbackLevel level() const { return level_; }
  // Score: always 0 in the "none" condition.
  std::int64_t score() const { return score_; }
  const StudyMeasures& measures() const { return measures_; }
  TaskPhase phase() const { return phase_; }
  const std::string& task_object() const { return task_object_; }
  int placement_target() const { return target_; }  // -1 when none

  // A simulator event (pickup, release, at rest, beyond/over table ...).
  // Events that do not concern the study return nothing.
  std::vector<StudyEvent> on_sim_event(const sim::SimEvent& e);
  // The participant named the object. Errors: "invalid_state" (field
  // "text") when no label was requested.
  Result<std::vector<StudyEvent>> on_label(std::string_view text);
  // Any participant command (resets the idle timer).
  void on_activity();
  // Idle check: at 20 s and at 30 s without activity, once each per idle
  // period (kIdle in every condition, phrases in "full" only).
  std::vector<StudyEvent> tick();

 private:
  void add_score(int delta, std::vector<StudyEvent>& out);
  void phrase(StudyEventType, std::string_view kind, std::string_view text,
              std::vector<StudyEvent>& out) const;
  template <std::size_t N>
  std::string_view pick(const std::array<std::string_view, N>& a);

  FeedbackLevel level_;
  const Clock& clock_;
  std::mt19937_64 rng_;
  std::int64_t score_ = 0;
  StudyMeasures measures_;
  TaskPhase phase_ = TaskPhase::kPickup;
  std::string task_object_;
  int target_ = -1;
  std::int64_t last_activity_ms_ = 0;
  int idle_stage_ = 0;  // 0 none yet, 1 after 20 s, 2 after 30 s
  bool off_table_ = false;
  bool rested_before_label_ = false;
};

}  // namespace grasplab::live
