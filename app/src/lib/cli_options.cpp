#include "rhp/app/cli_options.h"

namespace rhp::app {

void add_task_set_options(CLI::App& sub, TaskSetArgs& args) {
  sub.add_option("--action-space", args.action_space, "discrete or continuous")
      ->check(CLI::IsMember({"discrete", "continuous"}));
  sub.add_option("--tasks", args.tasks, "number of random tasks")->check(CLI::Range(1, 100000));
  sub.add_option("--seed", args.seed, "task seed");
  sub.add_option("--threads", args.threads, "episodes in parallel (0: one per core)")
      ->check(CLI::Range(0, 256));
  sub.add_option("--config", args.config, "simulation YAML (default: embedded defaults)");
}

void add_search_options(CLI::App& sub, AgentChoice& agent) {
  sub.add_option("--heuristic", agent.heuristic, "scripted, or a model file");
  sub.add_option("--rollouts", agent.rollouts, "RHP roll-outs per decision (one wave, N)")
      ->check(CLI::Range(1, 4096));
  sub.add_option("--horizon", agent.horizon, "RHP actions per roll-out (H)")
      ->check(CLI::Range(1, 64));
  sub.add_option("--planner-threads", agent.planner_threads,
                 "roll-out worker threads per RHP decision (episodes still run in parallel)")
      ->check(CLI::Range(1, 64));
}

EvalOptions eval_options_for(const TaskSetArgs& args) {
  EvalOptions options;
  if (!args.config.empty()) options.sim = sim::load_sim_config_file(args.config);
  options.space = sim::parse_action_space_kind(args.action_space);
  options.tasks = args.tasks;
  options.seed = args.seed;
  options.threads = args.threads;
  return options;
}

}  // namespace rhp::app
