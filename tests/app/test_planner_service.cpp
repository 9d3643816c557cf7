// The planner behind rt's DecisionSource: candidates ranked from a planner result (distinct first
// actions, best score first, each with the scene predicted after it), and the adapter over a
// running PlannerThread answering a request made from an observed scene.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>

#include "rhp/app/planner_decision_source.h"
#include "rhp/config/reader.h"
#include "rhp/hal/arm/arm_config.h"
#include "rhp/heuristic/scripted.h"
#include "rhp/rt/arm_motion.h"
#include "rhp/rt/control_loop.h"
#include "rhp/rt/executive.h"
#include "rhp/rt/rt_setup.h"
#include "rhp/sim/real_to_sim.h"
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

/// Waits (at most 120 s) for the decision of the newest request.
bool await_decision(PlannerDecisionSource& source, rt::Decision& decision) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < give_up) {
    if (source.poll(decision)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

TEST(PlannerDecisionSource, ReRootsAnAskAheadRequestOnTheObservationAtTheExecutingActionsStart) {
  PlannerServiceOptions o;
  o.planner.rollouts = 4;
  o.planner.horizon = 2;
  o.cpus = rt::thread_cpus();
  PlannerDecisionSource source(std::make_unique<heuristic::ScriptedHeuristic>(o.sim), o);
  const sim::Task task = sim::TaskGenerator(o.sim.task, o.sim.world).generate(5, 0);
  const sim::World world(task, o.sim.world);
  const scene::SceneState observed = world.scene_state();
  // The action executing: 6 cm back along the tool's approach axis (away from what it faces).
  const scene::ToolAction executing{-0.06, 0.0, 0.0, scene::JawCommand::kKeep};
  // Where the planner's model says the tool will be: the root a re-rooted request plans from.
  sim::World model(
      sim::model_task_from_scene(observed, std::vector<sim::ObjectPrior>(observed.objects.size())),
      o.sim.world);
  model.restore(sim::World::snapshot_of_scene(model.task(), o.sim.world, observed));
  (void)model.execute(executing);
  const scene::GripperState rerooted = model.scene_state().gripper;
  const scene::GripperState stale = observed.gripper;  // an old prediction that never moved
  ASSERT_GT(std::hypot(rerooted.x - stale.x, rerooted.y - stale.y), 0.04);

  rt::DecisionRequest request;
  request.id = 1;
  request.root = observed;  // the older prediction: the tool where it was
  request.has_observed_start = true;
  request.observed_start = observed;
  request.executing = executing;
  request.actions_taken = 1;
  request.deadline_ns = lockfree::monotonic_now_ns() + 300'000'000;
  source.request(request);
  rt::Decision decision;
  ASSERT_TRUE(await_decision(source, decision));
  EXPECT_EQ(source.rerooted(), 1U);
  const rt::Candidate& best = decision.ranked.front();
  ASSERT_TRUE(best.has_prediction);
  // The predicted tool is the candidate's action from the re-rooted root, not from the stale one.
  auto moved = [&](const scene::GripperState& g) {
    return scene::to_cell_action({g.x, g.y, g.yaw}, best.action).target;
  };
  const scene::PlanarPose from_rerooted = moved(rerooted);
  const scene::PlanarPose from_stale = moved(stale);
  const double d_rerooted = std::hypot(best.predicted.gripper.x - from_rerooted.x,
                                       best.predicted.gripper.y - from_rerooted.y);
  const double d_stale =
      std::hypot(best.predicted.gripper.x - from_stale.x, best.predicted.gripper.y - from_stale.y);
  EXPECT_LT(d_rerooted, d_stale) << "planned from the stale root";
  EXPECT_LT(d_rerooted, 0.02);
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

class StaticScene final : public rt::SceneSource {
 public:
  explicit StaticScene(scene::SceneState scene) : scene_(std::move(scene)) {}
  bool latest(scene::SceneState& out) override {
    out = scene_;
    return true;
  }

 private:
  scene::SceneState scene_;
};

class MotionCycle final : public rt::ControlCycle {
 public:
  explicit MotionCycle(rt::ArmMotion& motion) : motion_(motion) {}
  rt::CycleStatus on_cycle(const rt::CycleContext& context) noexcept override {
    bool ok = false;
    (void)motion_.step(context, ok);
    return ok ? rt::CycleStatus::kContinue : rt::CycleStatus::kFault;
  }

 private:
  rt::ArmMotion& motion_;
};

// The whole seam on real threads: the RHP planner thread behind the DecisionSource, the executive
// asking it (ahead, from predicted scenes), checking its candidates against the shipped cell's
// arm and handing trajectories to a control loop. The observed scene stays put (no world follows
// the arm here): what is tested is that decisions flow into executed trajectories, not success.
// No timing is asserted.
TEST(ExecutiveWithPlanner, PlannerDecisionsBecomeExecutedArmTrajectories) {
  const hal::arm::ArmConfig arm =
      hal::arm::load_arm_config(config::default_config_dir() + "/cell.yaml");
  PlannerServiceOptions o;
  o.planner.rollouts = 4;
  o.planner.horizon = 2;
  PlannerDecisionSource planner(std::make_unique<heuristic::ScriptedHeuristic>(o.sim), o);
  const sim::Task task = sim::TaskGenerator(o.sim.task, o.sim.world).generate(5, 1);
  StaticScene scenes(sim::World(task, o.sim.world).scene_state());

  rt::ArmMotion motion(arm.model, arm.motion.home);
  rt::ExecutiveConfig c;
  c.lead_ns = 100'000'000;
  c.replan_budget_ns = 150'000'000;
  c.min_budget_ns = 20'000'000;
  c.poll_period_ns = 1'000'000;
  rt::Executive executive(c, arm, 0.004, planner, scenes, motion, lockfree::monotonic_clock());
  MotionCycle cycle(motion);
  rt::LoopConfig loop_config;
  loop_config.rate_hz = 250.0;
  loop_config.rt.policy = rt::RtPolicy::kOff;
  rt::ControlLoop loop(loop_config, cycle);

  executive.start_task(arm.motion.home);
  loop.start();
  executive.start();
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (motion.completed() < 3 && executive.stats().state == rt::TaskState::kRunning &&
         std::chrono::steady_clock::now() < give_up)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  executive.request_stop();
  executive.join();
  loop.request_stop();
  loop.join();

  const rt::ExecutiveStats s = executive.stats();
  EXPECT_EQ(s.state, rt::TaskState::kRunning);
  EXPECT_GE(motion.completed(), 3U);
  EXPECT_EQ(motion.rejected(), 0U);
  EXPECT_GE(s.decisions, 3U);
  EXPECT_GE(s.ask_ahead_requests + s.replan_requests, 3U);
  EXPECT_EQ(s.handoff_full, 0U);
  EXPECT_GE(planner.stats().final_results_published, s.decisions);
  std::printf(
      "actions %llu, decisions %llu (late %llu), ask-ahead %llu, replans %llu, "
      "candidates refused %llu, planner misses %llu, held cycles %llu\n",
      static_cast<unsigned long long>(motion.completed()),
      static_cast<unsigned long long>(s.decisions),
      static_cast<unsigned long long>(s.late_decisions),
      static_cast<unsigned long long>(s.ask_ahead_requests),
      static_cast<unsigned long long>(s.replan_requests),
      static_cast<unsigned long long>(s.candidates_refused),
      static_cast<unsigned long long>(s.planner_misses),
      static_cast<unsigned long long>(motion.held_cycles()));
}

}  // namespace
}  // namespace rhp::app
