#include "rhp/app/agents.h"

#include <stdexcept>

#include "rhp/heuristic/default_models.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/model_info.h"
#include "rhp/heuristic/scripted.h"
#include "rhp/sim/planner.h"

namespace rhp::app {

std::unique_ptr<sim::Heuristic> make_heuristic(const std::string& heuristic,
                                               const sim::SimConfig& sim,
                                               sim::ActionSpaceKind space, bool greedy,
                                               double temperature) {
  if (heuristic == "scripted") return std::make_unique<heuristic::ScriptedHeuristic>(sim);
  const std::unique_ptr<sim::ActionSpace> action_space = sim::make_action_space(space, sim.actions);
  const std::string model = heuristic::resolve_model_choice(heuristic, space);
  try {
    heuristic::LearnedHeuristicOptions options;
    options.greedy = greedy;
    options.temperature = temperature;
    return std::make_unique<heuristic::LearnedHeuristic>(
        model, heuristic::requirements_for(*action_space, heuristic::ImageSpec{}), options);
  } catch (const std::runtime_error& e) {
    if (model != heuristic)
      throw std::invalid_argument("--heuristic default: the shipped " +
                                  std::string(sim::to_string(space)) + " model '" + model +
                                  "': " + e.what() +
                                  " (tools/train_models.sh trains it; RHP_MODEL_DIR names another "
                                  "directory; or use --heuristic scripted)");
    throw std::invalid_argument(
        "--heuristic '" + heuristic + "': " + e.what() +
        " (use --heuristic scripted, default or a model file of rhp train)");
  }
}

AgentFactory make_agent_factory(const AgentChoice& choice, const sim::SimConfig& sim) {
  // Fail early (before threads start) on a bad heuristic.
  (void)make_heuristic(choice.heuristic, sim, choice.action_space, choice.greedy,
                       choice.temperature);
  if (choice.heuristic != "scripted") heuristic::set_inference_threads(1);
  if (choice.planner == "none") {
    return [choice, sim]() -> std::unique_ptr<sim::Agent> {
      return std::make_unique<sim::PolicyAgent>(make_heuristic(
          choice.heuristic, sim, choice.action_space, choice.greedy, choice.temperature));
    };
  }
  if (choice.planner == "rhp") {
    if (choice.rollouts < 1 || choice.horizon < 1 || choice.planner_threads < 1 ||
        !(choice.budget_ms >= 0.0))
      throw std::invalid_argument(
          "--planner rhp: rollouts, horizon and planner threads must be "
          ">= 1 and the budget >= 0 ms");
    sim::PlannerOptions options;
    options.rollouts = choice.rollouts;
    options.horizon = choice.horizon;
    options.threads = choice.planner_threads;
    options.edge_risk_margin_m = choice.edge_risk_margin_m;
    options.edge_risk_cost = choice.edge_risk_cost;
    return [choice, sim, options]() -> std::unique_ptr<sim::Agent> {
      return std::make_unique<sim::RhpAgent>(
          make_heuristic(choice.heuristic, sim, choice.action_space, choice.greedy,
                         choice.temperature),
          sim, options, choice.budget_ms);
    };
  }
  throw std::invalid_argument("--planner '" + choice.planner + "' is not one of: none, rhp");
}

}  // namespace rhp::app
