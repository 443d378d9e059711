// Study rules per condition (paper §4.2): scores, Table 1 phrases, idle
// timers on a manual clock, the off-table warning, the task loop.
#include "grasplab/live/study_rules.hpp"

#include <algorithm>
#include <set>

#include <gtest/gtest.h>

namespace grasplab::live {
namespace {

sim::SimEvent ev(sim::SimEventType t, std::string object = "cup", int section = -1) {
  sim::SimEvent e;
  e.type = t;
  e.object = std::move(object);
  e.section = section;
  return e;
}

std::vector<StudyEvent> of(const std::vector<StudyEvent>& evs, StudyEventType t) {
  std::vector<StudyEvent> out;
  for (const StudyEvent& e : evs)
    if (e.type == t) out.push_back(e);
  return out;
}

template <std::size_t N>
bool in(const std::array<std::string_view, N>& a, const std::string& s) {
  return std::find(a.begin(), a.end(), s) != a.end();
}

// Runs one full task: pickup, label, place in `section` (target if -2).
std::vector<StudyEvent> pick_label_place(StudyRules& r, int section) {
  std::vector<StudyEvent> all = r.on_sim_event(ev(sim::SimEventType::kPickupSucceeded));
  Result<std::vector<StudyEvent>> l = r.on_label("mug");
  EXPECT_TRUE(l.ok());
  all.insert(all.end(), l->begin(), l->end());
  const int target = r.placement_target();
  std::vector<StudyEvent> p =
      r.on_sim_event(ev(sim::SimEventType::kObjectAtRest, "cup", section == -2 ? target : section));
  all.insert(all.end(), p.begin(), p.end());
  return all;
}

TEST(StudyRules, PhrasesAreTheOnesOfTable1) {
  EXPECT_EQ(kSuccessPhrases.size(), 6u);
  EXPECT_EQ(kFailurePhrases.size(), 5u);
  EXPECT_EQ(kSuccessPhrases[0], "Nice job!");
  EXPECT_EQ(kFailurePhrases[4], "Never give up!");
  EXPECT_EQ(kIdleFirstPhrases[1], "Take your time to figure it out...");
  EXPECT_EQ(kIdleSecondPhrase,
            "If you are confused, try clicking on the Show/Hide Instructions button below...");
  EXPECT_EQ(kOffTablePhrase, "You're holding an object off of the table edge");
}

TEST(StudyRules, ScoreConditionCountsPointsWithoutPhrases) {
  ManualClock clock;
  StudyRules r(FeedbackLevel::score, clock, 3);
  std::vector<StudyEvent> e = r.on_sim_event(ev(sim::SimEventType::kPickupSucceeded));
  ASSERT_EQ(of(e, StudyEventType::kScore).size(), 1u);
  EXPECT_EQ(of(e, StudyEventType::kScore)[0].delta, 100);
  EXPECT_EQ(r.score(), 100);
  EXPECT_TRUE(of(e, StudyEventType::kFeedback).empty());
  EXPECT_EQ(of(e, StudyEventType::kLabelRequested).size(), 1u);
  e = r.on_sim_event(ev(sim::SimEventType::kPickupFailed));
  EXPECT_EQ(r.score(), 90);
  EXPECT_TRUE(of(e, StudyEventType::kFeedback).empty());
  ASSERT_TRUE(r.on_label("mug").ok());
  e = r.on_sim_event(ev(sim::SimEventType::kObjectAtRest, "cup", r.placement_target()));
  EXPECT_EQ(of(e, StudyEventType::kPlacementSucceeded).size(), 1u);
  EXPECT_EQ(r.score(), 140);
  EXPECT_EQ(r.measures().successful_pickups, 1);
  EXPECT_EQ(r.measures().failed_pickups, 1);
  EXPECT_EQ(r.measures().successful_placements, 1);
  EXPECT_DOUBLE_EQ(r.measures().correct_placement_rate(), 1.0);
}

TEST(StudyRules, FullConditionAddsSuccessAndFailurePhrases) {
  ManualClock clock;
  StudyRules r(FeedbackLevel::full, clock, 5);
  std::vector<StudyEvent> e = r.on_sim_event(ev(sim::SimEventType::kPickupSucceeded));
  std::vector<StudyEvent> f = of(e, StudyEventType::kFeedback);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_TRUE(in(kSuccessPhrases, f[0].text)) << f[0].text;
  EXPECT_EQ(f[0].kind, "success");
  e = r.on_sim_event(ev(sim::SimEventType::kPickupFailed));
  f = of(e, StudyEventType::kFeedback);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_TRUE(in(kFailurePhrases, f[0].text)) << f[0].text;
  EXPECT_EQ(r.score(), 90);
  // a placement outside the target is a failure with a failure phrase
  ASSERT_TRUE(r.on_label("mug").ok());
  const int wrong = (r.placement_target() + 1) % kTableSections;
  e = r.on_sim_event(ev(sim::SimEventType::kObjectAtRest, "cup", wrong));
  ASSERT_EQ(of(e, StudyEventType::kPlacementFailed).size(), 1u);
  EXPECT_EQ(of(e, StudyEventType::kPlacementFailed)[0].section, wrong);
  f = of(e, StudyEventType::kFeedback);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_TRUE(in(kFailurePhrases, f[0].text));
  EXPECT_EQ(r.score(), 90);  // no points for a wrong section
  EXPECT_EQ(r.measures().failed_placements, 1);
  EXPECT_DOUBLE_EQ(r.measures().correct_placement_rate(), 0.0);
}

TEST(StudyRules, NoneConditionHasNoScoreAndNoPhrasesButKeepsMeasures) {
  ManualClock clock;
  StudyRules r(FeedbackLevel::none, clock, 5);
  std::vector<StudyEvent> all = pick_label_place(r, -2);
  std::vector<StudyEvent> f = r.on_sim_event(ev(sim::SimEventType::kPickupFailed));
  all.insert(all.end(), f.begin(), f.end());
  f = r.on_sim_event(ev(sim::SimEventType::kHeldBeyondTable));
  all.insert(all.end(), f.begin(), f.end());
  clock.advance_ms(31'000);
  f = r.tick();
  all.insert(all.end(), f.begin(), f.end());
  EXPECT_TRUE(of(all, StudyEventType::kScore).empty());
  EXPECT_TRUE(of(all, StudyEventType::kFeedback).empty());
  EXPECT_TRUE(of(all, StudyEventType::kOffTableWarning).empty());
  EXPECT_EQ(of(all, StudyEventType::kIdle).size(), 2u);  // idle is still recorded
  EXPECT_EQ(r.score(), 0);
  EXPECT_EQ(r.measures().successful_pickups, 1);
  EXPECT_EQ(r.measures().failed_pickups, 1);
  EXPECT_EQ(r.measures().successful_placements, 1);
}

TEST(StudyRules, TaskLoopLabelThenTargetThenResult) {
  ManualClock clock;
  StudyRules r(FeedbackLevel::score, clock, 9);
  EXPECT_EQ(r.phase(), TaskPhase::kPickup);
  Result<std::vector<StudyEvent>> early = r.on_label("mug");
  ASSERT_FALSE(early.ok());
  EXPECT_EQ(early.error().code, "invalid_state");
  EXPECT_EQ(early.error().field, "text");
  std::vector<StudyEvent> e = r.on_sim_event(ev(sim::SimEventType::kPickupSucceeded, "duck"));
  ASSERT_EQ(of(e, StudyEventType::kLabelRequested).size(), 1u);
  EXPECT_EQ(of(e, StudyEventType::kLabelRequested)[0].object, "duck");
  EXPECT_EQ(r.phase(), TaskPhase::kLabel);
  Result<std::vector<StudyEvent>> l = r.on_label("rubber duck");
  ASSERT_TRUE(l.ok());
  ASSERT_EQ(of(*l, StudyEventType::kPlacementTarget).size(), 1u);
  const int target = of(*l, StudyEventType::kPlacementTarget)[0].section;
  EXPECT_GE(target, 0);
  EXPECT_LT(target, 6);
  EXPECT_EQ(r.phase(), TaskPhase::kPlace);
  // another object coming to rest does not count
  EXPECT_TRUE(r.on_sim_event(ev(sim::SimEventType::kObjectAtRest, "cup", target)).empty());
  // a label is not accepted twice
  EXPECT_FALSE(r.on_label("again").ok());
  e = r.on_sim_event(ev(sim::SimEventType::kObjectAtRest, "duck", -1));  // fell off the table
  EXPECT_EQ(of(e, StudyEventType::kPlacementFailed).size(), 1u);
  EXPECT_EQ(r.phase(), TaskPhase::kPickup);
}

TEST(StudyRules, TargetSectionsAreRandomOverAllSix) {
  ManualClock clock;
  StudyRules r(FeedbackLevel::score, clock, 11);
  std::set<int> seen;
  for (int i = 0; i < 200; ++i) {
    (void)r.on_sim_event(ev(sim::SimEventType::kPickupSucceeded));
    ASSERT_TRUE(r.on_label("x").ok());
    seen.insert(r.placement_target());
    (void)r.on_sim_event(ev(sim::SimEventType::kObjectAtRest, "cup", 0));
  }
  EXPECT_EQ(seen.size(), 6u);
}

TEST(StudyRules, SameSeedSameChoices) {
  ManualClock clock;
  StudyRules a(FeedbackLevel::full, clock, 42), b(FeedbackLevel::full, clock, 42);
  for (int i = 0; i < 20; ++i) {
    auto ea = pick_label_place(a, 0), eb = pick_label_place(b, 0);
    ASSERT_EQ(ea.size(), eb.size());
    for (std::size_t k = 0; k < ea.size(); ++k) {
      EXPECT_EQ(ea[k].text, eb[k].text);
      EXPECT_EQ(ea[k].section, eb[k].section);
    }
  }
}

TEST(StudyRules, IdlePhrasesAt20And30SecondsOnce) {
  ManualClock clock;
  StudyRules r(FeedbackLevel::full, clock, 1);
  clock.advance_ms(19'999);
  EXPECT_TRUE(r.tick().empty());
  clock.advance_ms(1);
  std::vector<StudyEvent> e = r.tick();
  ASSERT_EQ(of(e, StudyEventType::kIdle).size(), 1u);
  EXPECT_EQ(of(e, StudyEventType::kIdle)[0].idle_ms, 20'000);
  ASSERT_EQ(of(e, StudyEventType::kFeedback).size(), 1u);
  EXPECT_TRUE(in(kIdleFirstPhrases, of(e, StudyEventType::kFeedback)[0].text));
  clock.advance_ms(5'000);
  EXPECT_TRUE(r.tick().empty());  // once per idle period
  clock.advance_ms(5'000);
  e = r.tick();
  ASSERT_EQ(of(e, StudyEventType::kFeedback).size(), 1u);
  EXPECT_EQ(of(e, StudyEventType::kFeedback)[0].text, kIdleSecondPhrase);
  clock.advance_ms(60'000);
  EXPECT_TRUE(r.tick().empty());
  // activity restarts the timer
  r.on_activity();
  clock.advance_ms(10'000);
  EXPECT_TRUE(r.tick().empty());
  clock.advance_ms(10'000);
  EXPECT_EQ(of(r.tick(), StudyEventType::kIdle).size(), 1u);
}

TEST(StudyRules, IdleScoreConditionHasNoPhrase) {
  ManualClock clock;
  StudyRules r(FeedbackLevel::score, clock, 1);
  clock.advance_ms(30'000);
  std::vector<StudyEvent> e = r.tick();
  EXPECT_EQ(of(e, StudyEventType::kIdle).size(), 2u);  // both thresholds passed at once
  EXPECT_TRUE(of(e, StudyEventType::kFeedback).empty());
}

TEST(StudyRules, OffTableWarningOnlyWithFullFeedback) {
  ManualClock clock;
  StudyRules full(FeedbackLevel::full, clock, 1), score(FeedbackLevel::score, clock, 1);
  std::vector<StudyEvent> e = full.on_sim_event(ev(sim::SimEventType::kHeldBeyondTable));
  ASSERT_EQ(of(e, StudyEventType::kOffTableWarning).size(), 1u);
  EXPECT_TRUE(of(e, StudyEventType::kOffTableWarning)[0].active);
  ASSERT_EQ(of(e, StudyEventType::kFeedback).size(), 1u);
  EXPECT_EQ(of(e, StudyEventType::kFeedback)[0].text, kOffTablePhrase);
  EXPECT_EQ(of(e, StudyEventType::kFeedback)[0].kind, "off_table");
  // repeated crossing reports are not repeated warnings
  EXPECT_TRUE(full.on_sim_event(ev(sim::SimEventType::kHeldBeyondTable)).empty());
  e = full.on_sim_event(ev(sim::SimEventType::kHeldOverTable));
  ASSERT_EQ(of(e, StudyEventType::kOffTableWarning).size(), 1u);
  EXPECT_FALSE(of(e, StudyEventType::kOffTableWarning)[0].active);
  EXPECT_TRUE(score.on_sim_event(ev(sim::SimEventType::kHeldBeyondTable)).empty());
}

TEST(StudyRules, DroppedBeforeLabelGivesNoTarget) {
  ManualClock clock;
  StudyRules r(FeedbackLevel::score, clock, 1);
  (void)r.on_sim_event(ev(sim::SimEventType::kPickupSucceeded));
  EXPECT_TRUE(r.on_sim_event(ev(sim::SimEventType::kObjectAtRest, "cup", 2)).empty());
  Result<std::vector<StudyEvent>> l = r.on_label("mug");
  ASSERT_TRUE(l.ok());  // the demonstration still gets its label
  EXPECT_TRUE(l->empty());
  EXPECT_EQ(r.phase(), TaskPhase::kPickup);
  EXPECT_EQ(r.measures().failed_placements, 0);
}

}  // namespace
}  // namespace grasplab::live
