// The planner behind rt's DecisionSource: candidates ranked from a planner result (distinct first
// actions, best score first, each with the scene predicted after it), and the adapter over a
// running PlannerThread answering a request made from an observed scene.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>

#include "rhp/app/planner_decision_source.h"
#include "rhp/heuristic/scripted.h"
#include "rhp/rt/rt_setup.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::app {
namespace {

sim::RolloutSummary rollout(int index, const sim::Action& first, double score, double target_x) {
  sim::RolloutSummary r;
  r.index = index;
  r.first_action = first;
  r.score = score;
  r.has_after_first = true;
  r.after_first.objects.resize(1);
  r.after_first.objects[0].x = target_x;
  return r;
}

const sim::Action kA{0.03, 0.0, 0.0, sim::JawCommand::kKeep};
const sim::Action kB{0.0, 0.03, 0.0, sim::JawCommand::kKeep};
const sim::Action kC{0.0, 0.0, 0.39, sim::JawCommand::kKeep};

TEST(RankCandidates, DistinctFirstActionsByTheirBestScore) {
  sim::PlanResult result;
  result.rollouts = {rollout(0, kA, 0.1, 1.0), rollout(1, kB, 0.7, 2.0), rollout(2, kA, 0.9, 3.0),
                     rollout(3, kC, 0.7, 4.0)};
  const std::vector<rt::Candidate> ranked = rank_candidates(result, 8);
  ASSERT_EQ(ranked.size(), 3U);
  EXPECT_EQ(ranked[0].action, kA);
  EXPECT_DOUBLE_EQ(ranked[0].score, 0.9);
  // The prediction is the one of the roll-out that gave the score (index 2), not of index 0.
  ASSERT_TRUE(ranked[0].has_prediction);
  EXPECT_DOUBLE_EQ(ranked[0].predicted.objects[0].x, 3.0);
  EXPECT_EQ(ranked[1].action, kB);  // ties keep roll-out order
  EXPECT_EQ(ranked[2].action, kC);
  EXPECT_EQ(rank_candidates(result, 2).size(), 2U);
}

TEST(RankCandidates, AFallbackResultGivesItsActionWithoutPrediction) {
  sim::PlanResult result;
  result.action = kC;
  result.score = 0.25;
  const std::vector<rt::Candidate> ranked = rank_candidates(result, 8);
  ASSERT_EQ(ranked.size(), 1U);
  EXPECT_EQ(ranked[0].action, kC);
  EXPECT_FALSE(ranked[0].has_prediction);
}

TEST(PlannerDecisionSource, AnswersARequestFromAnObservedSceneWithPredictions) {
  PlannerServiceOptions o;
  o.planner.rollouts = 4;
  o.planner.horizon = 2;
  o.cpus = rt::thread_cpus();  // a set the test may always use
  PlannerDecisionSource source(std::make_unique<heuristic::ScriptedHeuristic>(o.sim), o);

  const sim::Task task = sim::TaskGenerator(o.sim.task, o.sim.world).generate(5, 0);
  const sim::World world(task, o.sim.world);
  rt::DecisionRequest request;
  request.id = 1;
  request.root = world.scene_state();
  request.deadline_ns = lockfree::monotonic_now_ns() + 300'000'000;
  source.request(request);

  rt::Decision decision;
  bool answered = false;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!answered && std::chrono::steady_clock::now() < give_up) {
    answered = source.poll(decision);
    if (!answered) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_TRUE(answered);
  EXPECT_EQ(decision.request_id, 1U);
  ASSERT_FALSE(decision.ranked.empty());
  for (std::size_t i = 1; i < decision.ranked.size(); ++i) {
    EXPECT_GE(decision.ranked[i - 1].score, decision.ranked[i].score);
    EXPECT_FALSE(decision.ranked[i - 1].action == decision.ranked[i].action);
  }
  const rt::Candidate& best = decision.ranked.front();
  ASSERT_TRUE(best.has_prediction);
  ASSERT_EQ(best.predicted.objects.size(), request.root.objects.size());
  for (std::size_t i = 0; i < best.predicted.objects.size(); ++i)
    EXPECT_EQ(best.predicted.objects[i].id, request.root.objects[i].id);  // identity kept
  // Delivered once.
  EXPECT_FALSE(source.poll(decision));
}

std::set<std::string> thread_ids() {
  std::set<std::string> ids;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/task"))
    ids.insert(entry.path().filename().string());
  return ids;
}

/// The kernel's view of a thread's CPU set, e.g. "1" or "0-1".
std::string allowed_cpus(const std::string& tid) {
  std::ifstream status("/proc/self/task/" + tid + "/status");
  std::string line;
  const std::string key = "Cpus_allowed_list:";
  while (std::getline(status, line))
    if (line.rfind(key, 0) == 0) return line.substr(line.find_first_not_of(" \t", key.size()));
  return "?";
}

TEST(PlannerDecisionSource, PlannerThreadsRunOnTheConfiguredCpusAndTheCallerKeepsItsOwn) {
  const std::vector<int> mine = rt::thread_cpus();
  ASSERT_FALSE(mine.empty());
  const int cpu = mine.back();  // one CPU this test may use: the planner's set
  PlannerServiceOptions o;
  o.planner.rollouts = 4;
  o.planner.threads = 2;  // the planner thread and one pool worker
  o.cpus = {cpu};
  const std::set<std::string> before = thread_ids();
  PlannerDecisionSource source(std::make_unique<heuristic::ScriptedHeuristic>(o.sim), o);
  int started = 0;
  for (const std::string& tid : thread_ids()) {
    if (before.count(tid) != 0) continue;
    ++started;
    EXPECT_EQ(allowed_cpus(tid), std::to_string(cpu)) << "thread " << tid;
  }
  EXPECT_GE(started, 2);
  EXPECT_EQ(rt::thread_cpus(), mine);  // the constructing thread got its own set back
}

}  // namespace
}  // namespace rhp::app
