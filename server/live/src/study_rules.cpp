#include "grasplab/live/study_rules.hpp"

namespace grasplab::live {

std::string_view to_string(StudyEventType t) {
  switch (t) {
    case StudyEventType::kPickupSucceeded:
      return "pickup_succeeded";
    case StudyEventType::kPickupFailed:
      return "pickup_failed";
    case StudyEventType::kLabelRequested:
      return "label_requested";
    case StudyEventType::kPlacementTarget:
      return "placement_target";
    case StudyEventType::kPlacementSucceeded:
      return "placement_succeeded";
    case StudyEventType::kPlacementFailed:
      return "placement_failed";
    case StudyEventType::kScore:
      return "score";
    case StudyEventType::kFeedback:
      return "feedback";
    case StudyEventType::kIdle:
      return "idle";
    case StudyEventType::kOffTableWarning:
      return "off_table_warning";
  }
  return "unknown";
}

double StudyMeasures::correct_placement_rate() const {
  const std::int64_t n = successful_placements + failed_placements;
  return n == 0 ? 0.0 : static_cast<double>(successful_placements) / static_cast<double>(n);
}

StudyRules::StudyRules(FeedbackLevel level, const Clock& clock, std::uint64_t seed)
    : level_(level), clock_(clock), rng_(seed), last_activity_ms_(clock.now_ms()) {}

template <std::size_t N>
std::string_view StudyRules::pick(const std::array<std::string_view, N>& a) {
  std::uniform_int_distribution<std::size_t> d(0, N - 1);
  return a[d(rng_)];
}

void StudyRules::add_score(int delta, std::vector<StudyEvent>& out) {
  if (level_ == FeedbackLevel::none) return;  // no score at all without feedback
  score_ += delta;
  StudyEvent e;
  e.type = StudyEventType::kScore;
  e.score = score_;
  e.delta = delta;
  out.push_back(std::move(e));
}

void StudyRules::phrase(StudyEventType, std::string_view kind, std::string_view text,
                        std::vector<StudyEvent>& out) const {
  if (level_ != FeedbackLevel::full) return;  // phrases only with full feedback
  StudyEvent e;
  e.type = StudyEventType::kFeedback;
  e.kind = std::string(kind);
  e.text = std::string(text);
  out.push_back(std::move(e));
}

std::vector<StudyEvent> StudyRules::on_sim_event(const sim::SimEvent& se) {
  std::vector<StudyEvent> out;
  const std::string arm(sim::arm_name(se.arm));
  switch (se.type) {
    case sim::SimEventType::kPickupSucceeded: {
      ++measures_.successful_pickups;
      StudyEvent p;
      p.type = StudyEventType::kPickupSucceeded;
      p.object = se.object;
      p.arm = arm;
      out.push_back(std::move(p));
      add_score(kPickupPoints, out);
      phrase(StudyEventType::kFeedback, "success", pick(kSuccessPhrases), out);
      // a new pickup starts a new task (label, then placement)
      phase_ = TaskPhase::kLabel;
      task_object_ = se.object;
      target_ = -1;
      rested_before_label_ = false;
      StudyEvent l;
      l.type = StudyEventType::kLabelRequested;
      l.object = se.object;
      out.push_back(std::move(l));
      break;
    }
    case sim::SimEventType::kPickupFailed: {
      ++measures_.failed_pickups;
      StudyEvent p;
      p.type = StudyEventType::kPickupFailed;
      p.arm = arm;
      out.push_back(std::move(p));
      add_score(kFailedPickupPoints, out);
      phrase(StudyEventType::kFeedback, "failure", pick(kFailurePhrases), out);
      break;
    }
    case sim::SimEventType::kObjectAtRest: {
      if (se.object != task_object_) break;
      if (phase_ == TaskPhase::kLabel) {
        // dropped before it was named: the label is still wanted, but there
        // is nothing left to place
        rested_before_label_ = true;
        break;
      }
      if (phase_ != TaskPhase::kPlace) break;
      const bool inside = se.section == target_ && se.section >= 0;
      StudyEvent r;
      r.type = inside ? StudyEventType::kPlacementSucceeded : StudyEventType::kPlacementFailed;
      r.object = se.object;
      r.section = se.section;
      out.push_back(std::move(r));
      if (inside) {
        ++measures_.successful_placements;
        add_score(kPlacementPoints, out);
        phrase(StudyEventType::kFeedback, "success", pick(kSuccessPhrases), out);
      } else {
        ++measures_.failed_placements;
        phrase(StudyEventType::kFeedback, "failure", pick(kFailurePhrases), out);
      }
      phase_ = TaskPhase::kPickup;
      task_object_.clear();
      target_ = -1;
      break;
    }
    case sim::SimEventType::kHeldBeyondTable:
    case sim::SimEventType::kHeldOverTable: {
      const bool beyond = se.type == sim::SimEventType::kHeldBeyondTable;
      if (level_ != FeedbackLevel::full || beyond == off_table_) break;
      off_table_ = beyond;
      StudyEvent w;
      w.type = StudyEventType::kOffTableWarning;
      w.active = beyond;
      w.object = se.object;
      out.push_back(std::move(w));
      if (beyond) phrase(StudyEventType::kFeedback, "off_table", kOffTablePhrase, out);
      break;
    }
    case sim::SimEventType::kObjectReleased:
      // released while the warning was shown: the object is no longer held
      if (off_table_ && level_ == FeedbackLevel::full) {
        off_table_ = false;
        StudyEvent w;
        w.type = StudyEventType::kOffTableWarning;
        w.active = false;
        w.object = se.object;
        out.push_back(std::move(w));
      }
      break;
    default:
      break;
  }
  return out;
}

Result<std::vector<StudyEvent>> StudyRules::on_label(std::string_view text) {
  if (phase_ != TaskPhase::kLabel)
    return make_error("invalid_state", "no object is waiting for a label (pick one up first)",
                      "text");
  std::vector<StudyEvent> out;
  if (rested_before_label_) {
    phase_ = TaskPhase::kPickup;
    task_object_.clear();
    return out;
  }
  (void)text;
  std::uniform_int_distribution<int> d(0, kTableSections - 1);
  target_ = d(rng_);
  phase_ = TaskPhase::kPlace;
  StudyEvent t;
  t.type = StudyEventType::kPlacementTarget;
  t.object = task_object_;
  t.section = target_;
  out.push_back(std::move(t));
  return out;
}

void StudyRules::on_activity() {
  last_activity_ms_ = clock_.now_ms();
  idle_stage_ = 0;
}

std::vector<StudyEvent> StudyRules::tick() {
  std::vector<StudyEvent> out;
  const std::int64_t idle = clock_.now_ms() - last_activity_ms_;
  if (idle_stage_ < 1 && idle >= kIdleFirstMs) {
    idle_stage_ = 1;
    StudyEvent e;
    e.type = StudyEventType::kIdle;
    e.idle_ms = kIdleFirstMs;
    out.push_back(std::move(e));
    phrase(StudyEventType::kFeedback, "idle", pick(kIdleFirstPhrases), out);
  }
  if (idle_stage_ < 2 && idle >= kIdleSecondMs) {
    idle_stage_ = 2;
    StudyEvent e;
    e.type = StudyEventType::kIdle;
    e.idle_ms = kIdleSecondMs;
    out.push_back(std::move(e));
    phrase(StudyEventType::kFeedback, "idle", kIdleSecondPhrase, out);
  }
  return out;
}

}  // namespace grasplab::live
