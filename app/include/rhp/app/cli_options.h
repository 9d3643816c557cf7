#pragma once
// Command-line options shared by the subcommands that run episodes (eval, budget-sweep, ...), so
// that every command spells and checks them the same way.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

#include "rhp/app/agents.h"
#include "rhp/app/evaluation.h"

namespace rhp::app {

/// Which tasks to run, in which action space, on how many threads, with which simulation config.
struct TaskSetArgs {
  std::string action_space = "continuous";
  int tasks = 100;
  std::uint64_t seed = 1;
  int threads = 0;
  std::string config;
};

/// --action-space, --tasks, --seed, --threads, --config.
void add_task_set_options(CLI::App& sub, TaskSetArgs& args);
/// --heuristic, --rollouts, --horizon, --planner-threads (the search itself, not its budget).
void add_search_options(CLI::App& sub, AgentChoice& agent);
/// EvalOptions for the task set: loads and validates --config (throws config::ConfigError) and
/// parses the action space.
EvalOptions eval_options_for(const TaskSetArgs& args);

}  // namespace rhp::app
