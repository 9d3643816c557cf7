#pragma once
// Builds heuristics and agents from command-line choices.

#include <memory>
#include <string>

#include "rhp/app/evaluation.h"
#include "rhp/sim/config.h"
#include "rhp/sim/heuristic.h"

namespace rhp::app {

struct AgentChoice {
  /// "scripted", "default" (the shipped model of the action space, heuristic/default_models.h)
  /// or a model file (rhp train)
  std::string heuristic = "scripted";
  /// The action space a model file must have been trained for (commands set it from
  /// --action-space); the scripted heuristic serves both.
  sim::ActionSpaceKind action_space = sim::ActionSpaceKind::kContinuous;
  /// A model file's policy mode instead of samples (the Gaussian's mean, the likeliest primitive).
  bool greedy = false;
  /// A model file's sampling temperature (LearnedHeuristicOptions::temperature); 1: as trained.
  double temperature = 1.0;
  std::string planner = "none";  ///< "none" or "rhp"
  double budget_ms = 0.0;        ///< RHP time budget per decision; 0: unlimited
  int rollouts = 8;
  int horizon = 4;
  int planner_threads = 1;
  /// RHP's edge-risk cost (sim::PlannerOptions::edge_risk_margin_m, edge_risk_cost); 0: off.
  double edge_risk_margin_m = 0.0;
  double edge_risk_cost = 0.5;
};

/// "scripted", or a model file ("default": the shipped one of `space`) loaded as a LearnedHeuristic
/// (sampling its stochastic policy) and checked against `space` and the running image
/// specification. Throws std::invalid_argument with a clear message for an unknown choice or a
/// model file that cannot be used (missing, corrupt, or not matching: the model file's own
/// message).
std::unique_ptr<sim::Heuristic> make_heuristic(const std::string& heuristic,
                                               const sim::SimConfig& sim,
                                               sim::ActionSpaceKind space, bool greedy = false,
                                               double temperature = 1.0);
/// With a model file, sets libtorch's process-wide intra-op thread count to 1: episodes and
/// roll-out workers already run one per core.
AgentFactory make_agent_factory(const AgentChoice& choice, const sim::SimConfig& sim);

}  // namespace rhp::app
