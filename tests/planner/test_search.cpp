// The RHP search on one thread: the score formula on hand-built cases, best-first-action
// selection, the once-per-task World rule, termination by count/deadline/cancel, the fallback.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <set>

#include "planner_fixture.h"

namespace rhp::sim::test {
namespace {

constexpr Action kStay{0.0, 0.0, 0.0, JawCommand::kKeep};

class SearchTest : public ::testing::Test {
 protected:
  SimConfig sim_;
  std::unique_ptr<ActionSpace> space_ =
      make_action_space(ActionSpaceKind::kContinuous, sim_.actions);

  PlannerOptions options(int rollouts, int horizon) const {
    PlannerOptions o;
    o.rollouts = rollouts;
    o.horizon = horizon;
    return o;
  }
};

TEST_F(SearchTest, ScoreOfHorizonRolloutIsDiscountedRewardsPlusBootstrap) {
  // Staying put never ends the episode: every reward is the per-action cost, and the value at
  // the horizon is bootstrapped: R = c (1 + g + g^2 + g^3) + g^4 v.
  const double v = 0.37;
  Planner planner(std::make_unique<FixedHeuristic>(kStay, v), sim_, options(3, 4));
  const Task task = generated_task(sim_, 0);
  const SearchResult& r =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(3));
  const double g = sim_.reward.discount;
  const double c = sim_.reward.per_action;
  const double expected = c * (1.0 + g + g * g + g * g * g) + g * g * g * g * v;
  ASSERT_EQ(r.rollouts_completed, 3);
  for (const RolloutRecord& rec : r.rollouts) {
    EXPECT_NEAR(rec.score, expected, 1e-12);
    EXPECT_TRUE(rec.bootstrapped);
    EXPECT_EQ(rec.outcome, Outcome::kRunning);
    EXPECT_EQ(rec.actions.size(), 4u);
    EXPECT_EQ(rec.predicted.size(), 4u);
    EXPECT_DOUBLE_EQ(rec.bootstrap_value, v);
  }
  EXPECT_FALSE(r.fallback);
  EXPECT_EQ(r.stop, StopReason::kRolloutLimit);
}

TEST_F(SearchTest, ForcedFirstActionStartsEveryRolloutAndTheRestIsSampled) {
  // Evaluation of one action: each roll-out's first action is the forced one (clipped), the
  // later ones are the policy's samples (here: random turns, so they differ between roll-outs).
  Planner planner(std::make_unique<RandomTurnHeuristic>(), sim_, options(4, 3));
  const Task task = generated_task(sim_, 0);
  World world(task, sim_.world);
  const WorldSnapshot snapshot = world.snapshot();
  const Action forced{0.0, 0.0, 5.0, JawCommand::kKeep};  // beyond the turn limit: clipped
  Action clipped = forced;
  space_->clip(clipped);
  ASSERT_NE(clipped.dyaw, forced.dyaw) << "the test needs an action the space clips";
  SearchRoot root;
  root.task = &task;
  root.snapshot = &snapshot;
  root.seed = 11;
  root.first_action = &forced;
  const SearchResult& r = planner.search(root, *space_, TerminationCondition::rollout_limit(8));
  ASSERT_EQ(r.rollouts_completed, 8);
  std::set<double> second_turns;
  for (const RolloutRecord& rec : r.rollouts) {
    ASSERT_EQ(rec.actions.size(), 3u);
    EXPECT_EQ(rec.actions[0].dyaw, clipped.dyaw);
    second_turns.insert(rec.actions[1].dyaw);
  }
  EXPECT_GT(second_turns.size(), 1u) << "the actions after the first are sampled";
  EXPECT_EQ(r.action.dyaw, clipped.dyaw);
  // The next search without it samples its first actions again.
  root.first_action = nullptr;
  const SearchResult& free = planner.search(root, *space_, TerminationCondition::rollout_limit(8));
  std::set<double> first_turns;
  for (const RolloutRecord& rec : free.rollouts) first_turns.insert(rec.actions[0].dyaw);
  EXPECT_GT(first_turns.size(), 1u);
  EXPECT_EQ(first_turns.count(clipped.dyaw), 0u);
}

TEST_F(SearchTest, SuccessEndsRolloutWithoutBootstrap) {
  // The region is placed on the target: the first action ends the roll-out with success.
  Task task = generated_task(sim_, 1);
  task.region_x = task.objects[Task::kTargetIndex].x;
  task.region_y = task.objects[Task::kTargetIndex].y;
  Planner planner(std::make_unique<FixedHeuristic>(kStay, -5.0), sim_, options(2, 4));
  const SearchResult& r =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(2));
  ASSERT_EQ(r.rollouts_completed, 2);
  for (const RolloutRecord& rec : r.rollouts) {
    EXPECT_EQ(rec.outcome, Outcome::kSuccess);
    EXPECT_EQ(rec.actions.size(), 1u);
    EXPECT_FALSE(rec.bootstrapped);
    EXPECT_NEAR(rec.score, sim_.reward.per_action + sim_.reward.success, 1e-12);
  }
}

TEST_F(SearchTest, DropEndsRolloutWithDropReward) {
  // A clutter object placed beyond the table's edge counts as dropped after the first action.
  Task task = generated_task(sim_, 2);
  ObjectSpec off = task.objects[Task::kTargetIndex];
  off.x = sim_.world.table_size_x / 2.0 + 0.05;
  off.y = 0.0;
  task.objects.push_back(off);
  Planner planner(std::make_unique<FixedHeuristic>(kStay, 5.0), sim_, options(1, 4));
  const SearchResult& r =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(1));
  ASSERT_EQ(r.rollouts_completed, 1);
  EXPECT_EQ(r.rollouts[0].outcome, Outcome::kDropped);
  EXPECT_NEAR(r.rollouts[0].score, sim_.reward.per_action + sim_.reward.drop, 1e-12);
}

TEST(EdgeRisk, CostGrowsLinearlyAsACentreNearsAnEdge) {
  SceneState s;
  s.table_size_x = 0.6;
  s.table_size_y = 0.6;
  s.objects.resize(2);
  s.objects[0].x = 0.0;   // far from every edge
  s.objects[1].x = 0.29;  // 1 cm from the +x edge
  PlannerOptions o;
  EXPECT_EQ(edge_risk_cost(s, o), 0.0) << "off by default";
  o.edge_risk_margin_m = 0.04;
  o.edge_risk_cost = 0.5;
  EXPECT_NEAR(edge_risk_cost(s, o), 0.5 * (1.0 - 0.01 / 0.04), 1e-12);
  s.objects[1].x = 0.0;
  s.objects[1].y = -0.265;  // 3.5 cm from the -y edge: the nearest object counts
  EXPECT_NEAR(edge_risk_cost(s, o), 0.5 * (1.0 - 0.035 / 0.04), 1e-12);
  s.objects[1].y = -0.25;  // 5 cm: outside the margin
  EXPECT_EQ(edge_risk_cost(s, o), 0.0);
  s.objects[1].y = -0.31;  // beyond the edge: the full cost, no more
  EXPECT_DOUBLE_EQ(edge_risk_cost(s, o), 0.5);
}

TEST_F(SearchTest, EdgeRiskCostsEveryPredictedStepNearAnEdge) {
  // A clutter object 1.5 cm (centre) from the edge that staying put never moves: each step of
  // each roll-out costs the per-action reward plus the edge risk, and the score follows.
  Task task = generated_task(sim_, 2);
  ObjectSpec near = task.objects.back();
  near.yaw = 0.0;
  bool placed = false;  // on a side of the table clear of the task's objects and the gripper
  for (double side : {1.0, -1.0})
    for (double y : {0.0, 0.1, -0.1, 0.2, -0.2}) {
      if (placed) break;
      near.x = side * (sim_.world.table_size_x / 2.0 - 0.015);
      near.y = y;
      bool clear = std::hypot(task.gripper_x - near.x, task.gripper_y - near.y) > 0.15;
      for (const ObjectSpec& o : task.objects)
        clear = clear && std::hypot(o.x - near.x, o.y - near.y) > 0.12;
      placed = clear;
    }
  ASSERT_TRUE(placed) << "no clear place by an edge";
  task.objects.push_back(near);
  PlannerOptions plain = options(2, 3);
  PlannerOptions risky = plain;
  risky.edge_risk_margin_m = 0.04;
  risky.edge_risk_cost = 0.5;
  Planner without(std::make_unique<FixedHeuristic>(kStay, 0.2), sim_, plain);
  Planner with(std::make_unique<FixedHeuristic>(kStay, 0.2), sim_, risky);
  const SearchResult a =
      search_from_start(without, task, *space_, TerminationCondition::rollout_limit(2));
  const SearchResult& b =
      search_from_start(with, task, *space_, TerminationCondition::rollout_limit(2));
  ASSERT_EQ(a.rollouts.size(), 2U);
  ASSERT_EQ(b.rollouts.size(), 2U);
  const double g = sim_.reward.discount;
  for (std::size_t i = 0; i < 2; ++i) {
    ASSERT_EQ(b.rollouts[i].predicted.size(), 3U);
    double expected = 0.0;
    double discount = 1.0;
    for (std::size_t t = 0; t < 3; ++t) {
      const double cost = edge_risk_cost(b.rollouts[i].predicted[t], risky);
      EXPECT_GT(cost, 0.0) << "the object stays within the margin";
      EXPECT_NEAR(b.rollouts[i].rewards[t], a.rollouts[i].rewards[t] - cost, 1e-12);
      expected += discount * b.rollouts[i].rewards[t];
      discount *= g;
    }
    expected += discount * 0.2;
    EXPECT_NEAR(b.rollouts[i].score, expected, 1e-12);
    EXPECT_LT(b.rollouts[i].score, a.rollouts[i].score);
  }
  PlannerOptions bad = plain;
  bad.edge_risk_margin_m = -0.01;
  EXPECT_THROW(Planner(std::make_unique<FixedHeuristic>(kStay, 0.2), sim_, bad),
               std::invalid_argument);
}

TEST_F(SearchTest, TimeoutEndsRolloutWithoutBootstrap) {
  // Two actions before the episode's action limit: R = c + g c, no value term.
  Planner planner(std::make_unique<FixedHeuristic>(kStay, 0.9), sim_, options(1, 4));
  const Task task = generated_task(sim_, 3);
  const SearchResult& r =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(1), 7,
                        sim_.reward.max_actions - 2);
  ASSERT_EQ(r.rollouts_completed, 1);
  EXPECT_EQ(r.rollouts[0].outcome, Outcome::kTimeout);
  EXPECT_EQ(r.rollouts[0].actions.size(), 2u);
  const double c = sim_.reward.per_action;
  EXPECT_NEAR(r.rollouts[0].score, c + sim_.reward.discount * c, 1e-12);
}

TEST_F(SearchTest, ReturnsFirstActionOfBestRollout) {
  // Roll-outs turn randomly; the value is the final yaw, so the scores differ and the best is
  // the roll-out that turned furthest counter-clockwise.
  Planner planner(std::make_unique<RandomTurnHeuristic>(), sim_, options(8, 2));
  const Task task = generated_task(sim_, 4);
  const SearchResult& r =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(8));
  ASSERT_EQ(r.rollouts_completed, 8);
  int best = 0;
  for (int i = 1; i < 8; ++i)
    if (r.rollouts[static_cast<std::size_t>(i)].score >
        r.rollouts[static_cast<std::size_t>(best)].score)
      best = i;
  EXPECT_EQ(r.best_index, r.rollouts[static_cast<std::size_t>(best)].index);
  EXPECT_EQ(r.action, r.rollouts[static_cast<std::size_t>(best)].actions.front());
  EXPECT_DOUBLE_EQ(r.score, r.rollouts[static_cast<std::size_t>(best)].score);
  // The first actions differ between roll-outs, so choosing the best one matters.
  int same_as_best = 0;
  for (const RolloutRecord& rec : r.rollouts) same_as_best += rec.actions.front() == r.action;
  EXPECT_EQ(same_as_best, 1);
  ASSERT_NE(r.best(), nullptr);
  EXPECT_EQ(r.best()->index, r.best_index);
}

TEST_F(SearchTest, EqualScoresPickLowestIndex) {
  Planner planner(std::make_unique<FixedHeuristic>(kStay, 0.1), sim_, options(4, 1));
  const Task task = generated_task(sim_, 5);
  const SearchResult& r =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(8));
  EXPECT_EQ(r.rollouts_completed, 8);
  EXPECT_EQ(r.waves, 2);
  EXPECT_EQ(r.best_index, 0);
}

TEST_F(SearchTest, ScriptedRolloutScoresMatchTheirRewards) {
  heuristic::ScriptedHeuristic scripted(sim_);
  Planner planner(scripted.clone(), sim_, options(8, 4));
  const Task task = generated_task(sim_, 6);
  const SearchResult& r =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(8));
  ASSERT_EQ(r.rollouts_completed, 8);
  const double g = sim_.reward.discount;
  for (const RolloutRecord& rec : r.rollouts) {
    double expected = 0.0;
    double d = 1.0;
    for (double reward : rec.rewards) {
      expected += d * reward;
      d *= g;
    }
    if (rec.bootstrapped) {
      expected += d * rec.bootstrap_value;
      EXPECT_EQ(rec.actions.size(), 4u);
      EXPECT_DOUBLE_EQ(rec.bootstrap_value, scripted.value(rec.predicted.back()));
    }
    EXPECT_NEAR(rec.score, expected, 1e-12);
    EXPECT_EQ(rec.rewards.size(), rec.actions.size());
  }
  EXPECT_EQ(r.actions_simulated, [&] {
    int n = 0;
    for (const RolloutRecord& rec : r.rollouts) n += static_cast<int>(rec.actions.size());
    return n;
  }());
}

TEST_F(SearchTest, WorldsAreBuiltOncePerTask) {
  Planner planner(std::make_unique<FixedHeuristic>(kStay, 0.0), sim_, options(3, 1));
  const Task a = generated_task(sim_, 7);
  const Task b = generated_task(sim_, 8);
  (void)search_from_start(planner, a, *space_, TerminationCondition::rollout_limit(3));
  (void)search_from_start(planner, a, *space_, TerminationCondition::rollout_limit(3));
  EXPECT_EQ(planner.worlds_built(), 3);
  (void)search_from_start(planner, b, *space_, TerminationCondition::rollout_limit(3));
  EXPECT_EQ(planner.worlds_built(), 6);
}

TEST_F(SearchTest, RhpAgentPlansFromObservationsAndKeepsItsWorldsForTheEpisode) {
  SimConfig perturbed = sim_;
  perturbed.execution.mode = ExecutionMode::kPerturbed;
  heuristic::ScriptedHeuristic scripted(perturbed);
  RhpAgent agent(scripted.clone(), perturbed, options(4, 2), 0.0);
  Episode episode(generated_task(perturbed, 21), perturbed, ActionSpaceKind::kContinuous, 3);
  for (int k = 0; k < 4 && !episode.done(); ++k) {
    const Observation& seen = episode.observe();
    ASSERT_EQ(seen.exact_state, nullptr) << "perturbed execution shows no exact state";
    const Decision d = agent.decide(seen, episode.action_space(), 1, episode.actions_taken());
    EXPECT_EQ(d.rollouts, 4);
    episode.step(d.action);
  }
  // Every root is the same model (objects and region) in a new observed scene: no rebuilds.
  EXPECT_EQ(agent.planner().worlds_built(), 4);
}

TEST_F(SearchTest, RepeatedSearchIsReproducible) {
  heuristic::ScriptedHeuristic scripted(sim_);
  Planner planner(scripted.clone(), sim_, options(4, 3));
  const Task task = generated_task(sim_, 9);
  const SearchResult first =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(8), 11);
  const SearchResult& second =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(8), 11);
  ASSERT_EQ(first.rollouts.size(), second.rollouts.size());
  for (std::size_t i = 0; i < first.rollouts.size(); ++i) {
    EXPECT_EQ(first.rollouts[i].score, second.rollouts[i].score);
    EXPECT_EQ(first.rollouts[i].actions, second.rollouts[i].actions);
  }
  EXPECT_EQ(first.action, second.action);
}

TEST_F(SearchTest, CancelledBeforeStartFallsBackToPolicySample) {
  heuristic::ScriptedHeuristic scripted(sim_);
  Planner planner(scripted.clone(), sim_, options(4, 3));
  const Task task = generated_task(sim_, 10);
  TerminationCondition stop = TerminationCondition::rollout_limit(100);
  stop.terminate();
  const SearchResult& r = search_from_start(planner, task, *space_, stop, 5);
  EXPECT_EQ(r.stop, StopReason::kCancelled);
  EXPECT_EQ(r.rollouts_completed, 0);
  EXPECT_TRUE(r.fallback);
  // The fallback is roll-out 0's first sample: the same action a 1-roll-out search starts with.
  const Action fallback = r.action;
  const SearchResult& one =
      search_from_start(planner, task, *space_, TerminationCondition::rollout_limit(1), 5);
  EXPECT_EQ(fallback, one.rollouts[0].actions.front());
}

TEST_F(SearchTest, CancelAfterFirstWaveKeepsBestSoFar) {
  heuristic::ScriptedHeuristic scripted(sim_);
  Planner planner(scripted.clone(), sim_, options(4, 2));
  const Task task = generated_task(sim_, 11);
  World world(task, sim_.world);
  const WorldSnapshot snapshot = world.snapshot();
  SearchRoot root{&task, &snapshot, 0, 3};
  const TerminationCondition stop = TerminationCondition::rollout_limit(1000);
  int waves_seen = 0;
  const SearchResult& r = planner.search(root, *space_, stop, [&](const SearchResult& so_far) {
    ++waves_seen;
    EXPECT_FALSE(so_far.fallback);
    EXPECT_EQ(so_far.rollouts_completed, 4);
    stop.terminate();  // a copy held by the planner sees it
  });
  EXPECT_EQ(waves_seen, 1);
  EXPECT_EQ(r.stop, StopReason::kCancelled);
  EXPECT_EQ(r.rollouts_completed, 4);
  EXPECT_FALSE(r.fallback);
}

TEST_F(SearchTest, DeadlineStopsAnUnboundedSearch) {
  // Stated bound: the search returns within the budget plus 250 ms (2.5 s in sanitizer builds).
  // One action costs a few ms here, so the bound is generous; it guards against a search that
  // ignores the deadline (which would run 100000 roll-outs, minutes).
  heuristic::ScriptedHeuristic scripted(sim_);
  PlannerOptions o = options(8, 4);
  o.max_rollouts = 100000;
  Planner planner(scripted.clone(), sim_, o);
  const Task task = generated_task(sim_, 12);
  const double budget_ms = 40.0;
#ifdef RHP_SANITIZED
  const double overshoot_ms = 2500.0;
#else
  const double overshoot_ms = 250.0;
#endif
  const auto start = std::chrono::steady_clock::now();
  const SearchResult& r =
      search_from_start(planner, task, *space_, TerminationCondition::budget_ms(budget_ms));
  const double elapsed =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(r.stop, StopReason::kDeadline);
  EXPECT_LT(elapsed, budget_ms + overshoot_ms);
  EXPECT_LT(r.rollouts_started, 100000);
}

TEST_F(SearchTest, RolloutCutShortIsBootstrappedAtItsLastEvaluatedState) {
  // A predicate that stops the search after a fixed number of checks (one thread: the order of
  // checks is fixed) cuts every roll-out short after its first action and second query.
  const double v = 0.25;
  Planner planner(std::make_unique<FixedHeuristic>(kStay, v), sim_, options(2, 4));
  const Task task = generated_task(sim_, 14);
  std::atomic<int> checks{0};
  const TerminationCondition stop = TerminationCondition::predicate([&] { return ++checks >= 6; });
  const SearchResult& r = search_from_start(planner, task, *space_, stop);
  EXPECT_EQ(r.stop, StopReason::kPredicate);
  EXPECT_EQ(r.rollouts_completed, 0);
  ASSERT_GE(r.rollouts_truncated, 1);
  EXPECT_FALSE(r.fallback);
  const double g = sim_.reward.discount;
  for (const RolloutRecord& rec : r.rollouts) {
    ASSERT_TRUE(rec.truncated);
    ASSERT_GE(rec.actions.size(), 1u);
    double expected = 0.0;
    double d = 1.0;
    for (double reward : rec.rewards) {
      expected += d * reward;
      d *= g;
    }
    EXPECT_NEAR(rec.score, expected + d * v, 1e-12);
  }
}

TEST_F(SearchTest, ConditionsCombine) {
  const TerminationCondition a = TerminationCondition::rollout_limit(10);
  const TerminationCondition b = TerminationCondition::rollout_limit(4);
  const TerminationCondition both = a | b;
  EXPECT_EQ(both.max_rollouts(), 4);
  EXPECT_EQ(both.check(3), StopReason::kNone);
  EXPECT_EQ(both.check(4), StopReason::kRolloutLimit);
  a.terminate();
  EXPECT_EQ(both.check(0), StopReason::kCancelled);
  const TerminationCondition past =
      TerminationCondition::deadline(std::chrono::steady_clock::now() - std::chrono::seconds(1));
  EXPECT_EQ((b | past).check(0), StopReason::kDeadline);
  bool flag = false;
  const TerminationCondition p = TerminationCondition::predicate([&] { return flag; });
  EXPECT_EQ(p.check(0), StopReason::kNone);
  flag = true;
  EXPECT_EQ(p.check(0), StopReason::kPredicate);
}

TEST_F(SearchTest, RhpAgentDecidesWithNRollouts) {
  heuristic::ScriptedHeuristic scripted(sim_);
  PlannerOptions o = options(8, 4);
  RhpAgent agent(scripted.clone(), sim_, o, 0.0);
  Episode episode(generated_task(sim_, 13), sim_, ActionSpaceKind::kContinuous);
  const Decision d = agent.decide(episode.observe(), episode.action_space(), 1, 0);
  EXPECT_EQ(d.rollouts, 8);
  EXPECT_EQ(d.action, agent.last_result().action);
  EXPECT_NE(agent.name().find("rhp"), std::string::npos);
}

}  // namespace
}  // namespace rhp::sim::test
