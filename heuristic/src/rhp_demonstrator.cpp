#include "rhp/heuristic/rhp_demonstrator.h"

#include <chrono>
#include <stdexcept>
#include <string>

#include "rhp/heuristic/scripted.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/planner.h"

namespace rhp::heuristic {

const char* to_string(TeacherView view) {
  return view == TeacherView::kExact ? "exact" : "observed";
}

TeacherView parse_teacher_view(const std::string& text) {
  if (text == "exact") return TeacherView::kExact;
  if (text == "observed") return TeacherView::kObserved;
  throw std::invalid_argument("teacher view '" + text + "' is neither 'exact' nor 'observed'");
}

void validate(const RhpDemonstratorConfig& c) {
  if (c.rollouts < 1 || c.rollouts > 256)
    throw std::invalid_argument("rhp demonstrator: rollouts " + std::to_string(c.rollouts) +
                                " is out of range [1, 256]");
  if (c.horizon < 1 || c.horizon > 35)
    throw std::invalid_argument("rhp demonstrator: horizon " + std::to_string(c.horizon) +
                                " is out of range [1, 35]");
}

int primitive_of(const sim::ActionSpace& space, const sim::Action& action) {
  for (int i = 0; i < space.primitive_count(); ++i)
    if (space.primitive(i) == action) return i;
  return -1;
}

RhpDemoResult demonstrate_by_rhp(const sim::Task& task, const sim::SimConfig& sim,
                                 sim::ActionSpaceKind space, const RhpDemonstratorConfig& config,
                                 std::uint64_t seed, const HeuristicFactory& make_heuristic) {
  validate(config);
  const auto start = std::chrono::steady_clock::now();
  // kExact: the episode runs `task` as it is and the planner starts from its exact state (the
  // privileged teacher of the header); kObserved: the episode's own execution world and
  // observations.
  sim::SimConfig episode_config = sim;
  if (config.view == TeacherView::kExact)
    episode_config.execution.mode = sim::ExecutionMode::kExact;
  sim::Episode episode(task, episode_config, space, seed);
  sim::PlannerOptions options;
  options.rollouts = config.rollouts;
  options.horizon = config.horizon;
  options.threads = 1;  // collection runs one episode per core
  options.keep_predicted_states = false;
  std::unique_ptr<sim::Heuristic> guide =
      make_heuristic ? make_heuristic() : std::make_unique<ScriptedHeuristic>(sim);
  if (!guide) throw std::invalid_argument("rhp demonstrator: the heuristic factory gave none");
  sim::RhpAgent agent(std::move(guide), episode_config, options, /*budget_ms=*/0.0);

  RhpDemoResult result;
  result.executed_task = episode.executed_task();
  const sim::ActionSpace& actions = episode.action_space();
  for (int decision = 0; !episode.done(); ++decision) {
    DemoStep step;
    step.state = episode.world().scene_state();
    const sim::Observation& observation = episode.observe();
    const sim::Decision chosen = agent.decide(observation, actions, seed, decision);
    result.rollouts += chosen.rollouts;
    const sim::StepResult executed = episode.step(chosen.action);
    step.action = executed.executed;
    step.reward = executed.reward;
    step.vector = action_vector(step.action);
    if (actions.kind() == sim::ActionSpaceKind::kDiscrete) {
      step.primitive = primitive_of(actions, step.action);
      if (step.primitive < 0)
        throw std::logic_error("rhp demonstrator: executed action " +
                               scene::to_string(step.action) +
                               " is no primitive of the discrete space");
    }
    result.steps.push_back(step);
  }
  fill_returns_to_go(result.steps, sim.reward.discount);
  result.outcome = episode.outcome();
  result.solved = result.outcome == sim::Outcome::kSuccess;
  result.final_state = episode.world().scene_state();
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace rhp::heuristic
