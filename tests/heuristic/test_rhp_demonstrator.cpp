// The RHP demonstrator (expert iteration's teacher): whole episodes of RHP from the exact state,
// recorded as demonstrations that replay in the task's World, and its collection into a directory
// that holds one demonstrator's records.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "lone_target_task.h"
#include "rhp/heuristic/collect.h"
#include "rhp/heuristic/rhp_demonstrator.h"
#include "rhp/heuristic/scripted.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::heuristic {
namespace {

namespace fs = std::filesystem;
using sim::ActionSpaceKind;

using test_tasks::expect_rewards_of_a_success;
using test_tasks::lone_target_task;

/// Bit-for-bit equality of the poses and gripper state of two scenes.
void expect_same_scene(const sim::SceneState& a, const sim::SceneState& b, const std::string& at) {
  ASSERT_EQ(a.objects.size(), b.objects.size()) << at;
  for (std::size_t o = 0; o < a.objects.size(); ++o) {
    EXPECT_EQ(a.objects[o].x, b.objects[o].x) << at << ", object " << o;
    EXPECT_EQ(a.objects[o].y, b.objects[o].y) << at << ", object " << o;
    EXPECT_EQ(a.objects[o].z, b.objects[o].z) << at << ", object " << o;
    EXPECT_EQ(a.objects[o].yaw, b.objects[o].yaw) << at << ", object " << o;
    EXPECT_EQ(a.objects[o].dropped, b.objects[o].dropped) << at << ", object " << o;
  }
  EXPECT_EQ(a.gripper.x, b.gripper.x) << at;
  EXPECT_EQ(a.gripper.y, b.gripper.y) << at;
  EXPECT_EQ(a.gripper.yaw, b.gripper.yaw) << at;
  EXPECT_EQ(a.gripper.jaw_gap, b.gripper.jaw_gap) << at;
  EXPECT_EQ(a.gripper.jaw_closed, b.gripper.jaw_closed) << at;
  EXPECT_EQ(a.gripper.grasped, b.gripper.grasped) << at;
}

/// The scripted heuristic, counting the states it is asked about (shared by its clones).
class CountingHeuristic final : public sim::Heuristic {
 public:
  CountingHeuristic(const sim::SimConfig& sim, std::shared_ptr<std::atomic<int>> rows)
      : sim_(sim), inner_(sim), rows_(std::move(rows)) {}
  std::string name() const override { return "counting"; }
  void evaluate(const std::vector<const sim::SceneState*>& states, const sim::ActionSpace& space,
                const std::vector<sim::Rng*>& rngs,
                std::vector<sim::HeuristicOutput>& out) override {
    *rows_ += static_cast<int>(states.size());
    inner_.evaluate(states, space, rngs, out);
  }
  std::unique_ptr<sim::Heuristic> clone() const override {
    return std::make_unique<CountingHeuristic>(sim_, rows_);
  }

 private:
  sim::SimConfig sim_;
  ScriptedHeuristic inner_;
  std::shared_ptr<std::atomic<int>> rows_;
};

TEST(RhpDemonstrator, SolvesALoneTargetAndTheEpisodeReplaysExactly) {
  sim::SimConfig config;  // perturbed execution
  RhpDemonstratorConfig rhp;
  rhp.rollouts = 8;
  for (TeacherView view : {TeacherView::kObserved, TeacherView::kExact})
    for (ActionSpaceKind kind : {ActionSpaceKind::kContinuous, ActionSpaceKind::kDiscrete}) {
      SCOPED_TRACE(std::string(sim::to_string(kind)) + ", " + to_string(view));
      rhp.view = view;
      const RhpDemoResult result = demonstrate_by_rhp(lone_target_task(), config, kind, rhp, 3);
      if (view == TeacherView::kExact) {
        EXPECT_EQ(result.executed_task, lone_target_task()) << "the given task is the world";
      } else {
        // A perturbed copy: the same shapes and poses, another mass.
        ASSERT_EQ(result.executed_task.objects.size(), 1U);
        EXPECT_EQ(result.executed_task.objects[0].x, lone_target_task().objects[0].x);
        EXPECT_NE(result.executed_task.objects[0].mass_kg, lone_target_task().objects[0].mass_kg);
      }
      ASSERT_TRUE(result.solved) << sim::to_string(result.outcome);
      EXPECT_EQ(result.outcome, sim::Outcome::kSuccess);
      ASSERT_FALSE(result.steps.empty());
      EXPECT_LE(static_cast<int>(result.steps.size()), config.reward.max_actions);
      EXPECT_EQ(result.rollouts, rhp.rollouts * static_cast<int>(result.steps.size()))
          << "a count-limited search of N roll-outs per decision";

      // The recorded states are the executed ones: a fresh World running the actions passes
      // through them bit for bit and ends where the result says.
      sim::World world(result.executed_task, config.world);
      const auto space = sim::make_action_space(kind, config.actions);
      for (std::size_t k = 0; k < result.steps.size(); ++k) {
        const DemoStep& step = result.steps[k];
        expect_same_scene(world.scene_state(), step.state, "step " + std::to_string(k));
        sim::Action a = step.action;
        EXPECT_FALSE(space->clip(a)) << "step " << k << " lies in the action space";
        if (kind == ActionSpaceKind::kDiscrete) {
          ASSERT_GE(step.primitive, 0);
          EXPECT_EQ(space->primitive(step.primitive), step.action);
        } else {
          EXPECT_EQ(step.primitive, -1);
        }
        EXPECT_EQ(step.vector, action_vector(step.action));
        (void)world.execute(step.action);
      }
      expect_same_scene(world.scene_state(), result.final_state, "the end");
      EXPECT_EQ(sim::judge(world, static_cast<int>(result.steps.size()), config.reward),
                sim::Outcome::kSuccess);
      expect_rewards_of_a_success(result.steps, config.reward);
    }
}

TEST(RhpDemonstrator, IsDeterministicForASeedAndUsesTheGivenHeuristic) {
  sim::SimConfig config;
  RhpDemonstratorConfig rhp;
  rhp.rollouts = 4;
  rhp.horizon = 3;
  const sim::TaskGenerator generator(config.task, config.world);
  const sim::Task task = generator.generate(41, 2);  // hard profile: the target among clutter
  auto rows = std::make_shared<std::atomic<int>>(0);
  const HeuristicFactory counting = [&config, rows]() {
    return std::make_unique<CountingHeuristic>(config, rows);
  };
  const RhpDemoResult a =
      demonstrate_by_rhp(task, config, ActionSpaceKind::kContinuous, rhp, 17, counting);
  EXPECT_GE(*rows, a.rollouts) << "every roll-out asked the given heuristic at least once";
  const RhpDemoResult b = demonstrate_by_rhp(task, config, ActionSpaceKind::kContinuous, rhp, 17);
  ASSERT_EQ(a.steps.size(), b.steps.size()) << "the counting heuristic is the scripted one";
  for (std::size_t k = 0; k < a.steps.size(); ++k)
    EXPECT_EQ(a.steps[k].action, b.steps[k].action) << "step " << k;
  EXPECT_EQ(a.outcome, b.outcome);
  EXPECT_NE(a.outcome, sim::Outcome::kRunning) << "an episode runs to its end";
  EXPECT_EQ(a.solved, a.outcome == sim::Outcome::kSuccess);
  if (a.outcome == sim::Outcome::kTimeout) {
    EXPECT_EQ(static_cast<int>(a.steps.size()), config.reward.max_actions);
  }
}

TEST(RhpDemonstrator, RefusesAConfigurationOutOfRange) {
  RhpDemonstratorConfig bad;
  bad.rollouts = 0;
  try {
    validate(bad);
    FAIL() << "rollouts 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("rollouts 0"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("[1, 256]"), std::string::npos) << e.what();
  }
  bad = {};
  bad.horizon = 36;
  EXPECT_THROW(validate(bad), std::invalid_argument);
}

TEST(RhpDemonstrator, PrimitiveOfFindsOnlyExactPrimitives) {
  const sim::SimConfig config;
  const auto space = sim::make_action_space(ActionSpaceKind::kDiscrete, config.actions);
  for (int i = 0; i < space->primitive_count(); ++i)
    EXPECT_EQ(primitive_of(*space, space->primitive(i)), i);
  sim::Action between = space->primitive(0);
  between.dx += 1e-4;
  EXPECT_EQ(primitive_of(*space, between), -1);
}

class RhpCollectionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("rhp_rhpdemo_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// An RHP collection of lone targets (the hard profile without clutter), discrete, into dir_.
  [[nodiscard]] CollectOptions lone_target_collection(int rollouts, int tasks,
                                                      std::uint64_t seed) const {
    CollectOptions o;
    o.sim.task.min_clutter = 0;
    o.sim.task.max_clutter = 0;
    o.space = ActionSpaceKind::kDiscrete;
    o.demonstrator = Demonstrator::kRhp;
    o.rhp.rollouts = rollouts;
    o.tasks = tasks;
    o.seed = seed;
    o.out_dir = dir_.string();
    return o;
  }

  fs::path dir_;
};

TEST_F(RhpCollectionTest, CollectsEpisodesAndRefusesToMixDemonstrators) {
  CollectOptions o = lone_target_collection(/*rollouts=*/4, /*tasks=*/3, /*seed=*/9);
  o.threads = 2;
  const CollectSummary summary = run_collection(o);
  EXPECT_EQ(summary.tasks, 3);
  EXPECT_GE(summary.solved, 1) << "lone targets are within RHP's reach";

  const std::vector<Demonstration> demos =
      read_demo_directory(o.out_dir, demo_file_info(o.sim, o.space));
  ASSERT_EQ(demos.size(), 3U);
  const sim::TaskGenerator generator(o.sim.task, o.sim.world);
  for (const Demonstration& d : demos) {
    // The observing teacher ran its own perturbed copy of the nominal task, recorded as the
    // demonstration's World.
    const sim::Task nominal = generator.generate(9, d.task_index);
    ASSERT_EQ(d.task.objects.size(), nominal.objects.size());
    EXPECT_EQ(d.task.objects[0].x, nominal.objects[0].x);
    EXPECT_NE(d.task.objects[0].mass_kg, nominal.objects[0].mass_kg);
    if (!d.solved) {
      // A failed episode keeps its steps (for the value head): it ends in a drop or a timeout.
      ASSERT_FALSE(d.steps.empty()) << "a failed episode keeps its steps";
      EXPECT_TRUE(d.steps.back().reward < 0.0) << "no success reward at its end";
      continue;
    }
    EXPECT_EQ(d.expansions, o.rhp.rollouts * static_cast<int>(d.steps.size()));
    for (const DemoStep& s : d.steps) EXPECT_GE(s.primitive, 0);
    EXPECT_GT(d.steps.back().reward, 0.0) << "a solved demonstration ends at the goal";
    sim::World world(d.task, o.sim.world);
    for (const DemoStep& s : d.steps) (void)world.execute(s.action);
    EXPECT_EQ(sim::judge(world, static_cast<int>(d.steps.size()), o.sim.reward),
              sim::Outcome::kSuccess)
        << "task " << d.task_index << " replays to success in its recorded World";
  }
  std::ifstream in(dir_ / "collect_summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("demonstrator"), "rhp");
  EXPECT_EQ(j.at("rhp").at("rollouts"), 4);
  EXPECT_EQ(j.at("rhp").at("view"), "observed");
  EXPECT_EQ(j.at("rhp").at("failed_episodes"), "kept");
  EXPECT_FALSE(j.contains("rrt"));

  // The RRT must not add its paths to this directory.
  CollectOptions rrt = o;
  rrt.demonstrator = Demonstrator::kRrt;
  rrt.tasks = 4;
  try {
    (void)run_collection(rrt);
    FAIL() << "an RRT collection into an RHP directory was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'rhp' demonstrator"), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_demo_directory(o.out_dir, demo_file_info(o.sim, o.space)).size(), 3U)
      << "nothing was written";

  // Nor another RHP teacher: a different guide would mix two teachers' actions.
  CollectOptions other_guide = o;
  other_guide.rhp_heuristic_name = "some.model";
  other_guide.tasks = 4;
  try {
    (void)run_collection(other_guide);
    FAIL() << "a collection guided by another heuristic was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("some.model"), std::string::npos) << e.what();
  }
  // The same teacher resumes: the three tasks are kept, the fourth is added.
  CollectOptions resumed = o;
  resumed.tasks = 4;
  const CollectSummary more = run_collection(resumed);
  EXPECT_EQ(more.tasks_this_run, 1);
  EXPECT_EQ(more.tasks, 4);
}

TEST_F(RhpCollectionTest, AnInterruptedCollectionStillNamesItsTeacher) {
  // A run stopped after its first shard and before its summary: the marker names its teacher.
  CollectOptions o = lone_target_collection(/*rollouts=*/2, /*tasks=*/1, /*seed=*/5);
  o.rhp.horizon = 2;
  o.threads = 1;
  (void)run_collection(o);
  fs::remove(dir_ / "collect_summary.json");
  ASSERT_TRUE(fs::exists(dir_ / "demonstrator.json"));
  ASSERT_EQ(list_demo_files(o.out_dir).size(), 1U);

  CollectOptions rrt = o;
  rrt.demonstrator = Demonstrator::kRrt;
  EXPECT_THROW((void)run_collection(rrt), std::invalid_argument);

  // Records without marker or summary (written before the marker existed) are the RRT's.
  fs::remove(dir_ / "demonstrator.json");
  try {
    (void)run_collection(o);
    FAIL() << "RHP episodes were added to records of unknown (RRT) origin";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'rrt' demonstrator"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "demonstrator.json")) << "a refused run writes nothing";

  // A marker that is not one is refused by name.
  std::ofstream(dir_ / "demonstrator.json") << "[1, 2]\n";
  try {
    (void)run_collection(o);
    FAIL() << "a corrupt marker was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("demonstrator.json"), std::string::npos) << e.what();
  }
}

TEST(Demonstrator, ParsesItsNamesAndRefusesOthers) {
  EXPECT_EQ(parse_demonstrator("rrt"), Demonstrator::kRrt);
  EXPECT_EQ(parse_demonstrator("rhp"), Demonstrator::kRhp);
  EXPECT_STREQ(to_string(Demonstrator::kRhp), "rhp");
  EXPECT_THROW(parse_demonstrator("mcts"), std::invalid_argument);
  EXPECT_EQ(parse_teacher_view("exact"), TeacherView::kExact);
  EXPECT_EQ(parse_teacher_view("observed"), TeacherView::kObserved);
  EXPECT_THROW(parse_teacher_view("oracle"), std::invalid_argument);
}

}  // namespace
}  // namespace rhp::heuristic
