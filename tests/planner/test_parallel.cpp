// The search on several worker threads: bit-identical results for 1, 2 and 3 threads and for
// every batch mode, and cancellation from another thread.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "planner_fixture.h"

namespace rhp::sim::test {
namespace {

struct Outcomes {
  Action action;
  double score = 0.0;
  int best_index = -1;
  std::vector<RolloutRecord> rollouts;
};

Outcomes run(const SimConfig& sim, ActionSpaceKind kind, int threads, BatchMode batch,
             const Task& task, const WorldSnapshot& snapshot, int searches) {
  const auto space = make_action_space(kind, sim.actions);
  PlannerOptions o;
  o.rollouts = 6;
  o.horizon = 4;
  o.threads = threads;
  o.batch = batch;
  Planner planner(std::make_unique<heuristic::ScriptedHeuristic>(sim), sim, o);
  Outcomes out;
  // Several searches on the same planner: the Worlds' history across searches must not matter.
  for (int s = 0; s < searches; ++s) {
    SearchRoot root{&task, &snapshot, 3, 1000u + static_cast<std::uint64_t>(s)};
    const SearchResult& r = planner.search(root, *space, TerminationCondition::rollout_limit(12));
    out.action = r.action;
    out.score = r.score;
    out.best_index = r.best_index;
    out.rollouts = r.rollouts;
  }
  return out;
}

void expect_identical(const Outcomes& a, const Outcomes& b, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.action, b.action);
  EXPECT_EQ(a.score, b.score);  // bit-identical, not near
  EXPECT_EQ(a.best_index, b.best_index);
  ASSERT_EQ(a.rollouts.size(), b.rollouts.size());
  for (std::size_t i = 0; i < a.rollouts.size(); ++i) {
    EXPECT_EQ(a.rollouts[i].index, b.rollouts[i].index);
    EXPECT_EQ(a.rollouts[i].score, b.rollouts[i].score);
    EXPECT_EQ(a.rollouts[i].actions, b.rollouts[i].actions);
    ASSERT_EQ(a.rollouts[i].predicted.size(), b.rollouts[i].predicted.size());
    for (std::size_t k = 0; k < a.rollouts[i].predicted.size(); ++k) {
      const SceneState& sa = a.rollouts[i].predicted[k];
      const SceneState& sb = b.rollouts[i].predicted[k];
      for (std::size_t o = 0; o < sa.objects.size(); ++o) {
        EXPECT_EQ(sa.objects[o].x, sb.objects[o].x);
        EXPECT_EQ(sa.objects[o].y, sb.objects[o].y);
        EXPECT_EQ(sa.objects[o].yaw, sb.objects[o].yaw);
      }
    }
  }
}

class Determinism : public ::testing::TestWithParam<ActionSpaceKind> {};

TEST_P(Determinism, SameResultForOneTwoThreeThreadsAndEveryBatchMode) {
  SimConfig sim;
  const Task task = generated_task(sim, 21);
  // Plan from a state a few policy actions into the episode (objects moved, maybe grasped).
  Episode episode(task, sim, GetParam());
  heuristic::ScriptedHeuristic policy(sim);
  Rng rng(5);
  std::vector<HeuristicOutput> out;
  for (int i = 0; i < 3 && !episode.done(); ++i) {
    const SceneState s = episode.world().scene_state();
    policy.evaluate({&s}, episode.action_space(), {&rng}, out);
    episode.step(out[0].sample.action);
  }
  const WorldSnapshot snapshot = episode.world().snapshot();
  const Outcomes reference = run(sim, GetParam(), 1, BatchMode::kPerWorker, task, snapshot, 2);
  EXPECT_EQ(reference.rollouts.size(), 12u);
  for (int threads : {2, 3}) {
    expect_identical(reference,
                     run(sim, GetParam(), threads, BatchMode::kPerWorker, task, snapshot, 2),
                     std::to_string(threads) + " threads, per-worker");
  }
  expect_identical(reference, run(sim, GetParam(), 2, BatchMode::kGathered, task, snapshot, 2),
                   "2 threads, gathered");
  expect_identical(reference, run(sim, GetParam(), 3, BatchMode::kUnbatched, task, snapshot, 2),
                   "3 threads, unbatched");
}

INSTANTIATE_TEST_SUITE_P(BothSpaces, Determinism,
                         ::testing::Values(ActionSpaceKind::kContinuous,
                                           ActionSpaceKind::kDiscrete));

TEST(ParallelSearch, CancelFromAnotherThreadStopsTheSearch) {
  SimConfig sim;
  const auto space = make_action_space(ActionSpaceKind::kContinuous, sim.actions);
  PlannerOptions o;
  o.rollouts = 4;
  o.horizon = 3;
  o.threads = 2;
  o.max_rollouts = 1000000;
  Planner planner(std::make_unique<heuristic::ScriptedHeuristic>(sim), sim, o);
  const Task task = generated_task(sim, 22);
  World world(task, sim.world);
  const WorldSnapshot snapshot = world.snapshot();
  CancelToken token;
  std::atomic<int> waves{0};
  SearchResult result;
  std::thread searcher([&] {
    SearchRoot root{&task, &snapshot, 0, 9};
    result = planner.search(root, *space, TerminationCondition::cancelled_by(token),
                            [&](const SearchResult&) { waves.fetch_add(1); });
  });
  while (waves.load() < 2) std::this_thread::yield();
  token.cancel();
  searcher.join();
  EXPECT_EQ(result.stop, StopReason::kCancelled);
  EXPECT_GE(result.rollouts_completed, 8);
  EXPECT_LT(result.rollouts_started, 1000000);
  EXPECT_FALSE(result.fallback);
}

TEST(ParallelSearch, DeadlineWithThreads) {
  SimConfig sim;
  const auto space = make_action_space(ActionSpaceKind::kDiscrete, sim.actions);
  PlannerOptions o;
  o.threads = 2;
  o.max_rollouts = 100000;
  Planner planner(std::make_unique<heuristic::ScriptedHeuristic>(sim), sim, o);
  const Task task = generated_task(sim, 23);
  const SearchResult& r =
      search_from_start(planner, task, *space, TerminationCondition::budget_ms(30.0));
  EXPECT_EQ(r.stop, StopReason::kDeadline);
  EXPECT_LT(r.rollouts_started, 100000);
}

}  // namespace
}  // namespace rhp::sim::test
