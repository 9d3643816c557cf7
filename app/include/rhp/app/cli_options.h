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
  std::string task_profile;  ///< empty: the profile of --config, or the embedded default
  int objects = 0;           ///< 0: as the task profile draws it; 1..5: exactly this many
  std::string execution;     ///< empty: as --config says (default perturbed); exact|perturbed
  std::string cell;          ///< empty: the embedded gripper (config/cell.yaml's); a cell file
};

/// Allowed values of --objects: the target plus 0..4 clutter objects.
constexpr int kMinObjects = 1;
constexpr int kMaxObjects = 5;
/// Allowed values of --repeats.
constexpr int kMaxRepeats = 100;

/// --action-space, --tasks, --seed, --threads, --config, --task-profile, --objects, --execution,
/// --cell (the cell file whose `gripper:` section the simulation uses).
///
/// Precedence of the task distribution, lowest first: the embedded defaults; the --config file
/// (its `task` section); --task-profile, which replaces the whole `task` section by that profile's
/// defaults (values a --config file set there are dropped); --objects, which fixes the clutter
/// count (min_clutter = max_clutter = N - 1) of whatever profile results.
void add_task_set_options(CLI::App& sub, TaskSetArgs& args);
/// --repeats K (1..kMaxRepeats): K disjoint task sets of --tasks tasks each.
void add_repeats_option(CLI::App& sub, int& repeats);
/// --heuristic, --rollouts, --horizon, --planner-threads (the search itself, not its budget).
void add_search_options(CLI::App& sub, AgentChoice& agent);
/// EvalOptions for the task set: loads and validates --config (throws config::ConfigError), parses
/// the action space, applies --task-profile and --objects in the order documented above (throws
/// std::invalid_argument naming the flag for a bad value).
EvalOptions eval_options_for(const TaskSetArgs& args);

}  // namespace rhp::app
