#include "rhp/sim/episode.h"

#include <stdexcept>

namespace rhp::sim {

const char* to_string(Outcome outcome) {
  switch (outcome) {
    case Outcome::kRunning:
      return "running";
    case Outcome::kSuccess:
      return "success";
    case Outcome::kDropped:
      return "dropped";
    case Outcome::kTimeout:
      return "timeout";
  }
  return "unknown";
}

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

Episode::Episode(const Task& task, const SimConfig& config, ActionSpaceKind space)
    : config_(config),
      world_(task, config_.world),
      space_(make_action_space(space, config.actions)) {
  // A task can start solved or broken only if it was built by hand; judge it before any action.
  outcome_ = judge(world_, 0, config_.reward);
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
