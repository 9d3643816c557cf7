#include "rhp/app/agents.h"

#include <stdexcept>

#include "rhp/heuristic/scripted.h"

namespace rhp::app {

std::unique_ptr<sim::Heuristic> make_heuristic(const std::string& heuristic,
                                               const sim::SimConfig& sim) {
  if (heuristic == "scripted") return std::make_unique<heuristic::ScriptedHeuristic>(sim);
  throw std::invalid_argument("--heuristic '" + heuristic +
                              "': learned models are not available in this build yet; use "
                              "--heuristic scripted");
}

AgentFactory make_agent_factory(const AgentChoice& choice, const sim::SimConfig& sim) {
  // Fail early (before threads start) on a bad heuristic.
  (void)make_heuristic(choice.heuristic, sim);
  if (choice.planner == "none") {
    return [choice, sim]() -> std::unique_ptr<sim::Agent> {
      return std::make_unique<sim::PolicyAgent>(make_heuristic(choice.heuristic, sim));
    };
  }
  if (choice.planner == "rhp")
    throw std::invalid_argument("--planner rhp: the receding horizon planner is not built yet");
  throw std::invalid_argument("--planner '" + choice.planner + "' is not one of: none, rhp");
}

}  // namespace rhp::app
