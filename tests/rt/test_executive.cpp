// The executive against a fake decision source, with the control side (ArmMotion) stepped on the
// deadline grid of a ManualClock: ask-ahead timing, fallback to the next-best candidate, a stalled
// planner (hold, miss counted on the control side, re-plan from the actual scene, recovery), the
// task's end judged on the observed scene; and the executive and the control loop on their own
// threads (also run under TSan).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include "executive_fakes.h"
#include "rhp/rt/control_loop.h"

namespace rhp::rt {
namespace {

using testing::arm_with_short_reach;
using testing::candidate;
using testing::Rig;
using testing::scene_with_target_at;
using testing::to_far_corner;

constexpr scene::ToolAction kForward{0.03, 0.0, 0.1, scene::JawCommand::kKeep};
constexpr scene::ToolAction kLeft{0.0, 0.03, -0.1, scene::JawCommand::kKeep};
/// Reach of the rigs whose far workspace corner is out of reach (to_far_corner).
constexpr double kShortReach = 0.9;

ExecutiveConfig config() {
  ExecutiveConfig c;
  c.lead_ns = 40'000'000;
  c.replan_budget_ns = 300'000'000;
  c.min_budget_ns = 10'000'000;
  c.poll_period_ns = Rig::kPeriodNs;
  c.max_candidates = 4;
  return c;
}

/// A task from a target at (-0.1, 0) whose first decision is kForward, predicted to lead to
/// `predicted`: the first action starts and the executive asks ahead (two requests made).
void start_with_forward(Rig& rig, const scene::SceneState& predicted) {
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  rig.planner.answer(rig.planner.requests[0].id, {candidate(kForward, 1.0, &predicted)});
  rig.cycles(2);
}

void expect_joints_near(const hal::arm::JointVector& a, const hal::arm::JointVector& b) {
  for (std::size_t j = 0; j < hal::arm::kJointCount; ++j) EXPECT_NEAR(a[j], b[j], 1e-9) << j;
}

TEST(Executive, FirstRequestComesFromTheActualSceneWithTheReplanBudget) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  ASSERT_EQ(rig.planner.requests.size(), 1U);
  const DecisionRequest& r = rig.planner.requests[0];
  EXPECT_EQ(r.deadline_ns, rig.clock.now_ns() + config().replan_budget_ns);
  EXPECT_EQ(r.actions_taken, 0);
  EXPECT_DOUBLE_EQ(r.root.target().x, -0.1);
  // No answer yet: no second request while one is awaited.
  rig.cycles(20);
  EXPECT_EQ(rig.planner.requests.size(), 1U);
  EXPECT_EQ(rig.executive.stats().replan_requests, 1U);
}

TEST(Executive, AsksAheadFromThePredictedSceneDueLeadBeforeTheActionEnds) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  const scene::SceneState predicted = scene_with_target_at(-0.07, 0.01);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  rig.planner.answer(rig.planner.requests[0].id, {candidate(kForward, 1.0, &predicted)});
  rig.cycle();  // the executive takes the decision and hands over the trajectory
  ASSERT_EQ(rig.executive.stats().trajectories_submitted, 1U);
  // The next cycle starts it: its sample 0 is due at that cycle's deadline minus one period.
  rig.cycle();
  ASSERT_EQ(rig.motion.started(), 1U);
  const std::int64_t start_ns = rig.clock.now_ns() - Rig::kPeriodNs;
  const hal::arm::Trajectory first = rig.plan(rig.arm.motion.home, kForward);
  const std::int64_t ends_ns =
      start_ns + static_cast<std::int64_t>(first.cycle_count(Rig::kPeriodS)) * Rig::kPeriodNs;
  ASSERT_GT(ends_ns - config().lead_ns, rig.clock.now_ns() + config().min_budget_ns);

  ASSERT_EQ(rig.planner.requests.size(), 2U);  // asked in the same cycle the action started
  const DecisionRequest& ahead = rig.planner.requests[1];
  EXPECT_EQ(ahead.deadline_ns, ends_ns - config().lead_ns);
  EXPECT_EQ(ahead.actions_taken, 1);
  EXPECT_DOUBLE_EQ(ahead.root.target().x, -0.07);  // the predicted scene, not the observed one
  EXPECT_EQ(rig.executive.stats().ask_ahead_requests, 1U);
  // With it the observation as the action began and the action, for re-rooting.
  ASSERT_TRUE(ahead.has_observed_start);
  EXPECT_DOUBLE_EQ(ahead.observed_start.target().x, -0.1);
  EXPECT_EQ(ahead.executing, kForward);

  // Answered before the boundary: the second trajectory starts from the first one's goal in the
  // cycle after the first ends; no miss, nothing held.
  rig.planner.answer(ahead.id, {candidate(kLeft, 0.5, &predicted)});
  ASSERT_TRUE(rig.run_until([&] { return rig.motion.started() == 2; }));
  EXPECT_EQ(rig.clock.now_ns(), ends_ns + Rig::kPeriodNs);
  EXPECT_EQ(rig.motion.planner_misses(), 0U);
  EXPECT_EQ(rig.motion.held_cycles(), 0U);
  EXPECT_EQ(rig.motion.rejected(), 0U);
  const hal::arm::Trajectory second = rig.plan(first.goal(), kLeft);
  ASSERT_TRUE(rig.run_until([&] { return rig.motion.completed() == 2; }));
  expect_joints_near(rig.setpoint, second.goal());
}

TEST(Executive, AnAskAheadBudgetMakesTheDecisionDueSoonerThanLeadBeforeTheEnd) {
  // The same first action as above, whose end lies well beyond lead + 30 ms: capped at 30 ms
  // after the request. Then a cap longer than the action leaves the lead rule in charge.
  for (const std::int64_t cap_ns : {std::int64_t{30'000'000}, std::int64_t{60'000'000'000}}) {
    ExecutiveConfig c = config();
    c.ask_ahead_budget_ns = cap_ns;
    Rig rig(c);
    start_with_forward(rig, scene_with_target_at(-0.07, 0.01));
    ASSERT_EQ(rig.planner.requests.size(), 2U) << cap_ns;
    const std::int64_t start_ns = rig.clock.now_ns() - Rig::kPeriodNs;
    const hal::arm::Trajectory first = rig.plan(rig.arm.motion.home, kForward);
    const std::int64_t ends_ns =
        start_ns + static_cast<std::int64_t>(first.cycle_count(Rig::kPeriodS)) * Rig::kPeriodNs;
    const std::int64_t asked_ns = rig.clock.now_ns();
    ASSERT_GT(ends_ns - c.lead_ns, asked_ns + 30'000'000);
    EXPECT_EQ(rig.planner.requests[1].deadline_ns, std::min(ends_ns - c.lead_ns, asked_ns + cap_ns))
        << cap_ns;
  }
}

TEST(Executive, ShortActionsGetAtLeastTheMinimumBudget) {
  ExecutiveConfig c = config();
  c.lead_ns = 10'000'000'000;  // longer than any action: the deadline would lie in the past
  Rig rig(c);
  start_with_forward(rig, scene_with_target_at(-0.07, 0.0));
  ASSERT_EQ(rig.planner.requests.size(), 2U);
  EXPECT_EQ(rig.planner.requests[1].deadline_ns, rig.clock.now_ns() + c.min_budget_ns);
}

TEST(Executive, FallsBackToTheNextBestCandidateWhenTheArmRefusesTheBest) {
  Rig rig(config(), arm_with_short_reach(kShortReach));
  const scene::ToolAction kUnreachable = to_far_corner(rig.arm);
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  // The best first action leaves the workspace; the second is fine.
  rig.planner.answer(rig.planner.requests[0].id,
                     {candidate(kUnreachable, 2.0, nullptr), candidate(kLeft, 1.0, nullptr)});
  rig.cycle();
  const ExecutiveStats s = rig.executive.stats();
  EXPECT_EQ(s.candidates_refused, 1U);
  EXPECT_EQ(s.fallbacks, 1U);
  EXPECT_EQ(s.trajectories_submitted, 1U);
  ASSERT_TRUE(rig.run_until([&] { return rig.motion.completed() == 1; }));
  expect_joints_near(rig.setpoint, rig.plan(rig.arm.motion.home, kLeft).goal());
}

TEST(Executive, ATargetBeyondTheWorkspaceIsClampedToItsEdgeAsInThePlannersModel) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  rig.planner.answer(rig.planner.requests[0].id,
                     {candidate({1.5, 0.0, 0.0, scene::JawCommand::kKeep}, 1.0, nullptr)});
  rig.cycle();
  EXPECT_EQ(rig.executive.stats().candidates_refused, 0U);
  ASSERT_TRUE(rig.run_until([&] { return rig.motion.completed() == 1; }));
  const scene::PlanarPose end = rig.arm.model.forward(rig.setpoint);
  const hal::arm::ArmGeometry& g = rig.arm.model.geometry();
  const double to_edge = std::min({end.x - g.workspace_x_min, g.workspace_x_max - end.x,
                                   end.y - g.workspace_y_min, g.workspace_y_max - end.y});
  EXPECT_GE(to_edge, 0.0);
  EXPECT_LT(to_edge, 1e-3) << "the tool stopped at the workspace's edge";
}

TEST(Executive, ATurnTheWristCannotMakeIsMadeTheOtherWayRound) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  // From the home wrist angle (-3.1 rad, range +-4.7) a turn of -1.7 rad leaves the range; the
  // jaw's half-turn symmetry makes +1.44 rad the same jaw orientation.
  const scene::ToolAction turn{0.0, 0.0, -1.7, scene::JawCommand::kKeep};
  EXPECT_THROW((void)rig.plan(rig.arm.motion.home, turn), hal::arm::MotionRefused);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  rig.planner.answer(rig.planner.requests[0].id, {candidate(turn, 1.0, nullptr)});
  rig.cycle();
  EXPECT_EQ(rig.executive.stats().candidates_refused, 0U);
  ASSERT_TRUE(rig.run_until([&] { return rig.motion.completed() == 1; }));
  const double home_yaw = rig.arm.model.forward(rig.arm.motion.home).yaw;
  const double end_yaw = rig.arm.model.forward(rig.setpoint).yaw;
  // The same jaw orientation (modulo a half turn), reached the other way: not the refused one.
  EXPECT_NEAR(std::remainder(end_yaw - (home_yaw - 1.7), M_PI), 0.0, 1e-6);
  EXPECT_NEAR(std::abs(std::remainder(end_yaw - (home_yaw - 1.7), 2.0 * M_PI)), M_PI, 1e-6);
}

TEST(Executive, AResumedTaskCountsTheActionsBeforeItsPause) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  rig.executive.start_task(rig.arm.motion.home, 7);
  rig.cycle();
  ASSERT_EQ(rig.planner.requests.size(), 1U);
  EXPECT_EQ(rig.planner.requests[0].actions_taken, 7);
  // At the limit the task ends as timed out, counting those 7.
  Rig limit(config());
  limit.scenes.scene = scene_with_target_at(-0.1, 0.0);
  limit.executive.start_task(limit.arm.motion.home, config().rules.max_actions);
  limit.cycle();
  EXPECT_EQ(limit.executive.stats().state, TaskState::kTimedOut);
}

TEST(Executive, DecisionsWithoutAFeasibleCandidateEndTheTaskAfterThreeTries) {
  Rig rig(config(), arm_with_short_reach(kShortReach));
  const scene::ToolAction kUnreachable = to_far_corner(rig.arm);
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  rig.planner.auto_answer = [kUnreachable](const DecisionRequest& r) {
    Decision d;
    d.request_id = r.id;
    d.ranked = {candidate(kUnreachable, 1.0, nullptr)};
    return d;
  };
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycles(10);
  const ExecutiveStats s = rig.executive.stats();
  EXPECT_EQ(s.state, TaskState::kNoFeasibleAction);
  EXPECT_EQ(s.decisions_refused, static_cast<std::uint64_t>(Executive::kMaxRefusedDecisions));
  EXPECT_EQ(s.trajectories_submitted, 0U);
  EXPECT_EQ(rig.motion.started(), 0U);
}

TEST(Executive, StalledPlannerHoldsCountsAMissThenReplansFromTheActualSceneAndRecovers) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  const scene::SceneState predicted = scene_with_target_at(-0.07, 0.0);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  rig.planner.answer(rig.planner.requests[0].id, {candidate(kForward, 1.0, &predicted)});
  rig.cycles(2);
  ASSERT_EQ(rig.planner.requests.size(), 2U);  // the ask-ahead request: never answered (stall)
  const std::uint64_t ask_ahead_id = rig.planner.requests[1].id;
  const hal::arm::Trajectory first = rig.plan(rig.arm.motion.home, kForward);

  // The first action ends with nothing queued: the control side holds its goal and counts one
  // miss, then one held cycle per cycle.
  ASSERT_TRUE(rig.run_until([&] { return rig.motion.planner_misses() == 1; }));
  rig.cycles(25);
  EXPECT_EQ(rig.motion.planner_misses(), 1U);
  EXPECT_GE(rig.motion.held_cycles(), 25U);
  expect_joints_near(rig.setpoint, first.goal());
  EXPECT_FALSE(rig.motion.active());

  // The executive saw the miss and asked again, from the actual scene, with the replan budget.
  ASSERT_EQ(rig.planner.requests.size(), 3U);
  const DecisionRequest& replan = rig.planner.requests[2];
  EXPECT_DOUBLE_EQ(replan.root.target().x, -0.1);
  EXPECT_EQ(replan.actions_taken, 1);
  EXPECT_EQ(rig.executive.stats().planner_misses, 1U);
  EXPECT_EQ(rig.executive.stats().replan_requests, 2U);

  // The stalled answer arrives late: ignored. Then the re-plan's answer: executed.
  rig.planner.answer(ask_ahead_id, {candidate(kForward, 9.0, nullptr)});
  rig.cycle();
  EXPECT_EQ(rig.executive.stats().stale_decisions, 1U);
  EXPECT_EQ(rig.executive.stats().trajectories_submitted, 1U);
  rig.planner.answer(replan.id, {candidate(kLeft, 1.0, nullptr)});
  ASSERT_TRUE(rig.run_until([&] { return rig.motion.started() == 2; }, 10));
  const std::uint64_t held = rig.motion.held_cycles();
  ASSERT_TRUE(rig.run_until([&] { return rig.motion.completed() == 2; }));
  EXPECT_EQ(rig.motion.held_cycles(), held);  // no longer holding once it moves again
  EXPECT_EQ(rig.motion.rejected(), 0U);
  expect_joints_near(rig.setpoint, rig.plan(first.goal(), kLeft).goal());
}

TEST(Executive, SuccessOnTheObservedSceneEndsTheTaskWithoutAMiss) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  // The planner predicts that this action brings the target into the region.
  const scene::SceneState solved = scene_with_target_at(0.2, 0.21);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  rig.planner.answer(rig.planner.requests[0].id, {candidate(kForward, 1.0, &solved)});
  rig.cycles(3);
  // No ask-ahead from a predicted end of the task: it is judged on the observation instead.
  EXPECT_EQ(rig.planner.requests.size(), 1U);
  rig.scenes.scene = solved;  // what the camera will see once the action is done
  ASSERT_TRUE(rig.run_until([&] { return rig.executive.stats().state != TaskState::kRunning; }));
  EXPECT_EQ(rig.executive.stats().state, TaskState::kSucceeded);
  EXPECT_EQ(rig.motion.planner_misses(), 0U);  // a planned stop is not a planner miss
  EXPECT_EQ(rig.planner.requests.size(), 1U);
}

TEST(Executive, ADropOnTheObservedSceneEndsTheTask) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(0.35, 0.0);  // the target's centre is off the table
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  EXPECT_EQ(rig.executive.stats().state, TaskState::kDropped);
  EXPECT_TRUE(rig.planner.requests.empty());
}

TEST(Executive, WaitsForAnObservationBeforeItAsks) {
  Rig rig(config());
  rig.scenes.available = false;
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycles(5);
  EXPECT_TRUE(rig.planner.requests.empty());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  rig.scenes.available = true;
  rig.cycle();
  EXPECT_EQ(rig.planner.requests.size(), 1U);
}

TEST(Executive, StopTaskEndsItAtTheNextStepAndHandsOverNothingMore) {
  Rig rig(config());
  rig.scenes.scene = scene_with_target_at(-0.1, 0.0);
  rig.executive.start_task(rig.arm.motion.home);
  rig.cycle();
  rig.executive.stop_task();
  rig.planner.answer(rig.planner.requests[0].id, {candidate(kForward, 1.0, nullptr)});
  rig.cycles(50);
  EXPECT_EQ(rig.executive.stats().state, TaskState::kStopped);
  EXPECT_EQ(rig.executive.stats().trajectories_submitted, 0U);
  EXPECT_EQ(rig.motion.started(), 0U);
  EXPECT_EQ(rig.motion.planner_misses(), 0U);
}

TEST(Executive, RefusesBadConfiguration) {
  const hal::arm::ArmConfig arm =
      hal::arm::load_arm_config(std::string(RHP_TEST_DATA_DIR) + "/arm_good.yaml");
  testing::FakeDecisionSource planner;
  testing::FakeSceneSource scenes;
  ArmMotion motion(arm.model, arm.motion.home);
  lockfree::ManualClock clock;
  ExecutiveConfig c = config();
  c.min_budget_ns = c.replan_budget_ns + 1;
  EXPECT_THROW(Executive(c, arm, 0.004, planner, scenes, motion, clock), std::invalid_argument);
  c = config();
  c.ask_ahead_budget_ns = -1;
  EXPECT_THROW(Executive(c, arm, 0.004, planner, scenes, motion, clock), std::invalid_argument);
  c = config();
  c.max_candidates = 0;
  EXPECT_THROW(Executive(c, arm, 0.004, planner, scenes, motion, clock), std::invalid_argument);
}

// The real arrangement: the control loop on its thread steps ArmMotion; the executive on its own
// thread hands trajectories over; the planner answers at once. No timing is asserted (shared
// machines): only that actions chain through the wait-free handoff without a rejection.
class MotionCycle final : public ControlCycle {
 public:
  explicit MotionCycle(ArmMotion& motion) : motion_(motion) {}
  CycleStatus on_cycle(const CycleContext& context) noexcept override {
    bool ok = false;
    (void)motion_.step(context, ok);
    return ok ? CycleStatus::kContinue : CycleStatus::kFault;
  }

 private:
  ArmMotion& motion_;
};

TEST(ExecutiveThreads, ActionsChainFromTheExecutiveThreadToTheControlThread) {
  const hal::arm::ArmConfig arm =
      hal::arm::load_arm_config(std::string(RHP_TEST_DATA_DIR) + "/arm_good.yaml");
  ArmMotion motion(arm.model, arm.motion.home);
  testing::FakeDecisionSource planner;
  testing::FakeSceneSource scenes;
  scenes.scene = scene_with_target_at(-0.1, 0.0);
  const scene::SceneState predicted = scene_with_target_at(-0.09, 0.0);
  int n = 0;
  planner.auto_answer = [&](const DecisionRequest& r) {
    Decision d;
    d.request_id = r.id;
    const double sign = (n++ % 2 == 0) ? 1.0 : -1.0;  // back and forth
    d.ranked = {candidate({0.02 * sign, 0.0, 0.0, scene::JawCommand::kKeep}, 1.0, &predicted)};
    return d;
  };
  ExecutiveConfig c = config();
  c.poll_period_ns = 1'000'000;
  Executive executive(c, arm, 0.004, planner, scenes, motion, lockfree::monotonic_clock());
  MotionCycle cycle(motion);
  LoopConfig loop_config;
  loop_config.rate_hz = 250.0;
  loop_config.rt.policy = RtPolicy::kOff;
  ControlLoop loop(loop_config, cycle);

  executive.start_task(arm.motion.home);
  loop.start();
  executive.start();
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (motion.completed() < 4 && std::chrono::steady_clock::now() < give_up)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  executive.request_stop();
  executive.join();
  loop.request_stop();
  loop.join();

  EXPECT_GE(motion.completed(), 4U);
  EXPECT_EQ(motion.rejected(), 0U);
  const ExecutiveStats s = executive.stats();
  EXPECT_EQ(s.state, TaskState::kRunning);
  EXPECT_GE(s.trajectories_submitted, 4U);
  EXPECT_EQ(s.handoff_full, 0U);
}

}  // namespace
}  // namespace rhp::rt
