#include "rhp/sim/episode.h"

#include <stdexcept>

#include "rhp/sim/execution.h"

namespace rhp::sim {

Outcome judge(const World& world, int actions_taken, const RewardConfig& reward) {
  if (world.any_dropped()) return Outcome::kDropped;
  if (world.target_in_region()) return Outcome::kSuccess;
  if (actions_taken >= reward.max_actions) return Outcome::kTimeout;
  return Outcome::kRunning;
}

double reward_for(Outcome outcome, const RewardConfig& reward) {
  double r = reward.per_action;
  if (outcome == Outcome::kSuccess) r += reward.success;
  if (outcome == Outcome::kDropped) r += reward.drop;
  return r;
}

double action_efficiency(int objects, int actions) {
  return actions > 0 ? static_cast<double>(objects) / actions : 0.0;
}

namespace {
// Stream of an episode's perturbation and observation noise, apart from the agent's streams.
constexpr std::uint64_t kExecutionStream = 0x65786563ULL;  // "exec"

Task make_executed_task(const Task& task, const ExecutionConfig& execution, Rng& rng) {
  return execution.mode == ExecutionMode::kPerturbed ? perturb_task(task, execution, rng) : task;
}
}  // namespace

Episode::Episode(const Task& task, const SimConfig& config, ActionSpaceKind space,
                 std::uint64_t execution_seed)
    : config_(config),
      nominal_task_(task),
      execution_rng_(Rng::derive(execution_seed, kExecutionStream)),
      world_(make_executed_task(task, config_.execution, execution_rng_), config_.world),
      space_(make_action_space(space, config.actions)) {
  // A task can start solved or broken only if it was built by hand; judge it before any action.
  outcome_ = judge(world_, 0, config_.reward);
}

const Observation& Episode::observe() {
  observation_.model = &nominal_task_;
  observation_.actions_taken = actions_;
  if (config_.execution.mode == ExecutionMode::kExact) {
    world_.scene_state(observation_.scene);
    exact_state_ = world_.snapshot();
    observation_.exact_state = &exact_state_;
  } else {
    world_.scene_state(truth_);
    observe_scene(truth_, config_.execution, execution_rng_, observation_.scene);
    observation_.exact_state = nullptr;
  }
  return observation_;
}

StepResult Episode::step(const Action& action) {
  if (done())
    throw std::logic_error(std::string("Episode::step: episode is over (") + to_string(outcome_) +
                           ")");
  StepResult result;
  result.executed = action;
  result.clipped = space_->clip(result.executed);
  if (result.clipped) ++clipped_;
  result.physics = world_.execute(result.executed);
  ++actions_;
  outcome_ = judge(world_, actions_, config_.reward);
  result.outcome = outcome_;
  result.reward = reward_for(outcome_, config_.reward);
  total_reward_ += result.reward;
  return result;
}

}  // namespace rhp::sim
