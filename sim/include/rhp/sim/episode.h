#pragma once
// Episode rules of the task (README "The task"): success when the target is in the region, failure
// when any object drops off the table (checked first: a drop is a failure even if the target is in
// the region), failure when max_actions have been taken. Rewards per action come from RewardConfig.

#include <memory>
#include <string>

#include "rhp/sim/action.h"
#include "rhp/sim/agent.h"
#include "rhp/sim/config.h"
#include "rhp/sim/world.h"

namespace rhp::sim {

using scene::Outcome;  // rhp/scene/judgement.h: the rules stated once

/// Outcome of the world's current state after `actions_taken` actions.
Outcome judge(const World& world, int actions_taken, const RewardConfig& reward);
/// Reward of one action that led to `outcome`.
double reward_for(Outcome outcome, const RewardConfig& reward);
/// Action efficiency of a successful episode: objects in the scene / actions taken.
double action_efficiency(int objects, int actions);

struct StepResult {
  Action executed;  ///< the action after clipping to the action space
  bool clipped = false;
  double reward = 0.0;
  Outcome outcome = Outcome::kRunning;
  ActionResult physics;
};

/// One episode: the executed World, an action space, the rules and the counters. Under perturbed
/// execution (config.execution) the World runs a perturbed copy of `task` (drawn from
/// `execution_seed`) and observations carry pose noise; `task` itself stays the agent's model.
class Episode {
 public:
  Episode(const Task& task, const SimConfig& config, ActionSpaceKind space,
          std::uint64_t execution_seed = 0);

  /// A fresh observation of the current state (draws new observation noise). The reference stays
  /// valid until the next call.
  const Observation& observe();

  /// Clips `action` to the action space (counted), executes it, judges the outcome. Throws
  /// std::logic_error if the episode is already over.
  StepResult step(const Action& action);

  [[nodiscard]] Outcome outcome() const { return outcome_; }
  [[nodiscard]] bool done() const { return outcome_ != Outcome::kRunning; }
  [[nodiscard]] int actions_taken() const { return actions_; }
  [[nodiscard]] int clipped_actions() const { return clipped_; }
  [[nodiscard]] double total_reward() const { return total_reward_; }
  [[nodiscard]] World& world() { return world_; }
  [[nodiscard]] const World& world() const { return world_; }
  [[nodiscard]] const ActionSpace& action_space() const { return *space_; }
  [[nodiscard]] const SimConfig& config() const { return config_; }
  /// The task as the agent knows it (nominal masses and frictions) and as executed.
  [[nodiscard]] const Task& nominal_task() const { return nominal_task_; }
  [[nodiscard]] const Task& executed_task() const { return world_.task(); }

 private:
  SimConfig config_;
  Task nominal_task_;
  Rng execution_rng_;
  World world_;
  Observation observation_;
  SceneState truth_;  ///< scratch: the executed state an observation is drawn from
  WorldSnapshot exact_state_;
  std::unique_ptr<ActionSpace> space_;
  Outcome outcome_ = Outcome::kRunning;
  int actions_ = 0;
  int clipped_ = 0;
  double total_reward_ = 0.0;
};

}  // namespace rhp::sim
