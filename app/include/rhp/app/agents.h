#pragma once
// Builds heuristics and agents from command-line choices.

#include <memory>
#include <string>

#include "rhp/app/evaluation.h"
#include "rhp/sim/config.h"
#include "rhp/sim/heuristic.h"

namespace rhp::app {

struct AgentChoice {
  std::string heuristic = "scripted";  ///< "scripted" or a model file
  std::string planner = "none";        ///< "none" or "rhp"
  double budget_ms = 0.0;              ///< RHP time budget per decision; 0: unlimited
  int rollouts = 8;
  int horizon = 4;
  int planner_threads = 1;
};

/// Throws std::invalid_argument with a clear message for an unknown or unavailable choice.
std::unique_ptr<sim::Heuristic> make_heuristic(const std::string& heuristic,
                                               const sim::SimConfig& sim);
AgentFactory make_agent_factory(const AgentChoice& choice, const sim::SimConfig& sim);

}  // namespace rhp::app
