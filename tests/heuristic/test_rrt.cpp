#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "lone_target_task.h"
#include "rhp/config/reader.h"
#include "rhp/heuristic/rrt.h"
#include "rhp/heuristic/training_config.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/task_generator.h"
#include "rhp/sim/world.h"

namespace rhp::heuristic {
namespace {

using sim::ActionSpaceKind;

using test_tasks::expect_rewards_of_a_success;
using test_tasks::lone_target_task;

/// Replays `steps` in a fresh World of `task`: every step's recorded state must equal the
/// replay's, no object may drop, and the last action must reach the region.
void expect_replays_to_success(const sim::Task& task, const sim::SimConfig& config,
                               const RrtResult& result) {
  sim::World world(task, config.world);
  for (std::size_t k = 0; k < result.steps.size(); ++k) {
    const sim::SceneState now = world.scene_state();
    const DemoStep& step = result.steps[k];
    ASSERT_EQ(now.objects.size(), step.state.objects.size());
    for (std::size_t o = 0; o < now.objects.size(); ++o) {
      EXPECT_EQ(now.objects[o].x, step.state.objects[o].x) << "step " << k << " object " << o;
      EXPECT_EQ(now.objects[o].y, step.state.objects[o].y) << "step " << k << " object " << o;
    }
    EXPECT_EQ(now.gripper.x, step.state.gripper.x) << "step " << k;
    (void)world.execute(step.action);
    EXPECT_FALSE(world.any_dropped()) << "a demonstration never drops (step " << k << ")";
    const sim::Outcome outcome = sim::judge(world, static_cast<int>(k) + 1, config.reward);
    if (k + 1 < result.steps.size()) {
      EXPECT_EQ(outcome, sim::Outcome::kRunning) << "step " << k;
    } else {
      EXPECT_EQ(outcome, sim::Outcome::kSuccess);
    }
  }
}

TEST(Rrt, SolvesALoneTargetInBothSpacesAndTheDemonstrationReplaysToSuccess) {
  const sim::SimConfig config;
  for (ActionSpaceKind kind : {ActionSpaceKind::kContinuous, ActionSpaceKind::kDiscrete}) {
    RrtConfig rrt;
    rrt.max_expansions = 400;
    const RrtResult result = solve_rrt(lone_target_task(), config, kind, rrt, 7);
    ASSERT_TRUE(result.solved) << sim::to_string(kind) << ": " << result.stats.expansions
                               << " expansions";
    ASSERT_FALSE(result.steps.empty());
    EXPECT_LE(static_cast<int>(result.steps.size()), config.reward.max_actions);
    EXPECT_LE(result.stats.expansions, rrt.max_expansions);
    expect_replays_to_success(lone_target_task(), config, result);
    expect_rewards_of_a_success(result.steps, config.reward);
    EXPECT_DOUBLE_EQ(result.steps.back().return_to_go, result.steps.back().reward);
    const auto space = sim::make_action_space(kind, config.actions);
    for (const DemoStep& s : result.steps) {
      sim::Action a = s.action;
      EXPECT_FALSE(space->clip(a)) << "demonstrated actions lie in the action space";
      if (kind == ActionSpaceKind::kDiscrete) {
        ASSERT_GE(s.primitive, 0);
        EXPECT_EQ(space->primitive(s.primitive), s.action);
      } else {
        EXPECT_EQ(s.primitive, -1);
      }
    }
  }
}

TEST(Rrt, SolvesAHardTaskWithoutDropsAndIsDeterministicForASeed) {
  const sim::SimConfig config;
  const sim::TaskGenerator generator(config.task, config.world);
  const sim::Task task = generator.generate(3, 1);
  RrtConfig rrt;
  rrt.max_expansions = 300;
  const RrtResult a = solve_rrt(task, config, ActionSpaceKind::kContinuous, rrt, 11);
  const RrtResult b = solve_rrt(task, config, ActionSpaceKind::kContinuous, rrt, 11);
  EXPECT_EQ(a.solved, b.solved);
  EXPECT_EQ(a.stats.expansions, b.stats.expansions);
  EXPECT_EQ(a.stats.nodes, b.stats.nodes);
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (std::size_t k = 0; k < a.steps.size(); ++k) EXPECT_EQ(a.steps[k].action, b.steps[k].action);
  if (a.solved) expect_replays_to_success(task, config, a);
}

TEST(Rrt, HonoursTheExpansionLimit) {
  const sim::SimConfig config;
  RrtConfig rrt;
  rrt.max_expansions = 5;
  const RrtResult result =
      solve_rrt(lone_target_task(), config, ActionSpaceKind::kContinuous, rrt, 1);
  EXPECT_FALSE(result.solved) << "no lone-target task is solved in 5 actions from 10 cm behind";
  EXPECT_TRUE(result.stats.hit_expansion_limit);
  EXPECT_EQ(result.stats.expansions, 5);
  EXPECT_TRUE(result.steps.empty());
  EXPECT_LE(result.stats.nodes, 6);
}

TEST(Rrt, HonoursTheTimeLimit) {
  const sim::SimConfig config;
  const sim::TaskGenerator generator(config.task, config.world);
  RrtConfig rrt;
  rrt.time_limit_s = 0.05;
  rrt.max_expansions = 1000000;
  const RrtResult result =
      solve_rrt(generator.generate(5, 2), config, ActionSpaceKind::kDiscrete, rrt, 1);
  EXPECT_TRUE(result.solved || result.stats.hit_time_limit);
  // The limit is checked between expansions; one expansion propagates a few actions of ~10 ms.
  EXPECT_LT(result.stats.wall_s, 1.0);
}

sim::SceneState scene_with_object_near_edge() {
  sim::SceneState s;
  sim::SceneObject target;
  target.size_x = target.size_y = 0.04;
  target.height = 0.05;
  target.x = 0.25;  // 5 cm from the +x edge (table half-size 0.3)
  target.y = 0.0;
  target.is_target = true;
  s.objects.push_back(target);
  s.gripper.x = 0.15;
  s.gripper.y = 0.0;
  s.gripper.yaw = 0.0;  // facing +x: forward pushes the object over the edge
  s.gripper.jaw_gap = s.jaw_open_gap;
  return s;
}

TEST(RrtPrecheck, RefusesAPushOffTheEdgeAndPassesASafeMove) {
  const sim::SimConfig config;
  const RrtConfig rrt;
  const sim::SceneState s = scene_with_object_near_edge();
  sim::Action push;
  push.dx = 0.15;
  ASSERT_NE(precheck_action(s, push, config.world, rrt), nullptr);
  EXPECT_EQ(std::string(precheck_action(s, push, config.world, rrt)),
            "pushes an object off the table");
  sim::Action away;
  away.dx = -0.1;
  EXPECT_EQ(precheck_action(s, away, config.world, rrt), nullptr);
  sim::Action short_push;
  short_push.dx = 0.02;  // stops well before the object would leave
  EXPECT_EQ(precheck_action(s, short_push, config.world, rrt), nullptr);
}

TEST(RrtPrecheck, RefusesJawNoOpsLeavingTheWorkspaceAndCarryingOffTheTable) {
  const sim::SimConfig config;
  const RrtConfig rrt;
  sim::SceneState s = scene_with_object_near_edge();
  sim::Action open;
  open.jaw = sim::JawCommand::kOpen;
  EXPECT_NE(precheck_action(s, open, config.world, rrt), nullptr) << "the jaw is open already";
  sim::Action close;
  close.jaw = sim::JawCommand::kClose;
  EXPECT_EQ(precheck_action(s, close, config.world, rrt), nullptr);
  sim::Action far;
  far.dx = -0.15;
  s.gripper.x = -0.3;  // 0.45 m out: beyond the 8 cm workspace margin
  EXPECT_NE(precheck_action(s, far, config.world, rrt), nullptr);
  // Held target 5 cm ahead of the tool, carried 10 cm further towards the +x edge.
  s = scene_with_object_near_edge();
  s.gripper.x = 0.2;
  s.gripper.jaw_closed = true;
  s.gripper.grasped = 0;
  sim::Action carry;
  carry.dx = 0.1;
  EXPECT_EQ(std::string(precheck_action(s, carry, config.world, rrt)),
            "carries the held object off the table");
}

TEST(RrtConfigFile, TheShippedFileIsTheEmbeddedDefaults) {
  const TrainingConfig loaded =
      load_training_config_file(config::default_config_dir() + "/training.yaml");
  const RrtConfig d;
  EXPECT_EQ(loaded.rrt.max_expansions, d.max_expansions);
  EXPECT_EQ(loaded.rrt.time_limit_s, d.time_limit_s);
  EXPECT_EQ(loaded.rrt.goal_bias, d.goal_bias);
  EXPECT_EQ(loaded.rrt.goal_candidates, d.goal_candidates);
  EXPECT_EQ(loaded.rrt.random_candidates, d.random_candidates);
  EXPECT_EQ(loaded.rrt.goal_revisit_penalty, d.goal_revisit_penalty);
  EXPECT_EQ(loaded.rrt.target_weight, d.target_weight);
  EXPECT_EQ(loaded.rrt.tool_weight, d.tool_weight);
  EXPECT_EQ(loaded.rrt.yaw_weight_m_per_rad, d.yaw_weight_m_per_rad);
  EXPECT_EQ(loaded.rrt.min_state_change_m, d.min_state_change_m);
  EXPECT_EQ(loaded.rrt.min_state_change_rad, d.min_state_change_rad);
  EXPECT_EQ(loaded.rrt.sample_edge_margin_m, d.sample_edge_margin_m);
  EXPECT_EQ(loaded.rrt.edge_check_margin_m, d.edge_check_margin_m);
  const ImitationConfig i;
  EXPECT_EQ(loaded.imitation.epochs, i.epochs);
  EXPECT_EQ(loaded.imitation.batch, i.batch);
  EXPECT_EQ(loaded.imitation.lr, i.lr);
  EXPECT_EQ(loaded.imitation.weight_decay, i.weight_decay);
  EXPECT_EQ(loaded.imitation.entropy_penalty, i.entropy_penalty);
  EXPECT_EQ(loaded.imitation.value_weight, i.value_weight);
  EXPECT_EQ(loaded.imitation.failed_value_weight, i.failed_value_weight);
  EXPECT_EQ(loaded.imitation.validation_share, i.validation_share);
  EXPECT_EQ(loaded.imitation.patience, i.patience);
  EXPECT_EQ(loaded.imitation.min_improvement, i.min_improvement);
  EXPECT_EQ(loaded.imitation.observation_noise, i.observation_noise);
  EXPECT_EQ(loaded.imitation.gradient_clip_norm, i.gradient_clip_norm);
  EXPECT_EQ(loaded.imitation.seed, i.seed);
}

TEST(RrtConfigFile, BadValuesAreRefusedWithKeyValueAndRange) {
  try {
    (void)load_training_config_file(std::string(RHP_TEST_DATA_DIR) + "/bad_rrt_goal_bias.yaml");
    FAIL() << "goal_bias 1.5 accepted";
  } catch (const config::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("rrt.goal_bias"), std::string::npos) << what;
    EXPECT_NE(what.find("1.5"), std::string::npos) << what;
    EXPECT_NE(what.find("bad_rrt_goal_bias.yaml"), std::string::npos) << what;
  }
  try {
    (void)load_training_config_file(std::string(RHP_TEST_DATA_DIR) +
                                    "/bad_imitation_unknown_key.yaml");
    FAIL() << "unknown key accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("learning_rate"), std::string::npos) << e.what();
  }
  try {
    (void)load_training_config_file(std::string(RHP_TEST_DATA_DIR) +
                                    "/bad_imitation_failed_weight.yaml");
    FAIL() << "failed_value_weight 150 accepted";
  } catch (const config::ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("imitation.failed_value_weight"), std::string::npos) << what;
    EXPECT_NE(what.find("150"), std::string::npos) << what;
    EXPECT_NE(what.find("100"), std::string::npos) << what << " (the allowed range)";
    EXPECT_NE(what.find("bad_imitation_failed_weight.yaml:3"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace rhp::heuristic
