#include "rhp/app/cli_options.h"

#include <stdexcept>

namespace rhp::app {
namespace {

/// Validator for an integer in [lo, hi]; the message names the value and the allowed range
/// (CLI11 prefixes the flag).
CLI::Validator int_in_range(int lo, int hi, const std::string& meaning) {
  const std::string range = std::to_string(lo) + ".." + std::to_string(hi);
  return CLI::Validator(
      [lo, hi, range, meaning](std::string& value) -> std::string {
        int parsed = 0;
        std::size_t used = 0;
        try {
          parsed = std::stoi(value, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != value.size() || parsed < lo || parsed > hi)
          return "value '" + value + "' is not allowed: expected an integer in " + range + " (" +
                 meaning + ")";
        return "";
      },
      "INT in " + range);
}

CLI::Validator task_profile_name() {
  return CLI::Validator(
      [](std::string& value) -> std::string {
        if (value == "hard" || value == "sparse") return "";
        return "value '" + value + "' is not a task profile: expected hard or sparse";
      },
      "hard|sparse");
}

}  // namespace

void add_task_set_options(CLI::App& sub, TaskSetArgs& args) {
  sub.add_option("--action-space", args.action_space, "discrete or continuous")
      ->check(CLI::IsMember({"discrete", "continuous"}));
  sub.add_option("--tasks", args.tasks, "number of random tasks")->check(CLI::Range(1, 100000));
  sub.add_option("--seed", args.seed, "task seed");
  sub.add_option("--threads", args.threads, "episodes in parallel (0: one per core)")
      ->check(CLI::Range(0, 256));
  sub.add_option("--config", args.config, "simulation YAML (default: embedded defaults)");
  sub.add_option("--task-profile", args.task_profile,
                 "task distribution: hard (the default) or sparse; replaces the whole task "
                 "section, also one read from --config")
      ->check(task_profile_name());
  sub.add_option("--objects", args.objects,
                 "exactly N objects per task (target + N-1 clutter), N in 1..5; applied after "
                 "--config and --task-profile")
      ->check(int_in_range(kMinObjects, kMaxObjects, "target plus 0-4 clutter objects"));
  sub.add_option("--execution", args.execution,
                 "perturbed (the default: executed masses and frictions differ from the "
                 "planner's model, observed poses are noisy) or exact (the model is the world)")
      ->check(CLI::IsMember({"exact", "perturbed"}));
  sub.add_option("--cell", args.cell,
                 "cell file whose gripper: section the simulation uses (default: the embedded "
                 "one, equal to config/cell.yaml)");
}

void add_repeats_option(CLI::App& sub, int& repeats) {
  sub.add_option("--repeats", repeats,
                 "K disjoint task sets of --tasks tasks each (same seed, task indices first + "
                 "r * tasks + [0, tasks)); reports mean +- sample std across them")
      ->check(int_in_range(1, kMaxRepeats, "number of task sets"));
}

void add_search_options(CLI::App& sub, AgentChoice& agent) {
  sub.add_option(
      "--heuristic", agent.heuristic,
      "scripted, default (the shipped model of the action space) or a model file (rhp train)");
  sub.add_flag("--greedy", agent.greedy,
               "a model file's policy acts by its mode (the Gaussian's mean, the likeliest "
               "primitive) instead of sampling");
  sub.add_option("--temperature", agent.temperature,
                 "a model file's sampling temperature: its std times this, its logits divided by "
                 "it (1: as trained)")
      ->check(CLI::Range(0.05, 20.0));
  sub.add_option("--rollouts", agent.rollouts, "RHP roll-outs per decision (one wave, N)")
      ->check(CLI::Range(1, 4096));
  sub.add_option("--horizon", agent.horizon, "RHP actions per roll-out (H)")
      ->check(CLI::Range(1, 64));
  sub.add_option("--planner-threads", agent.planner_threads,
                 "roll-out worker threads per RHP decision (episodes still run in parallel)")
      ->check(CLI::Range(1, 64));
  sub.add_option("--edge-risk-margin", agent.edge_risk_margin_m,
                 "RHP: a predicted state with an object's centre this close to a table edge (m) "
                 "costs up to --edge-risk-cost per step (0: off)")
      ->check(CLI::Range(0.0, 0.2));
  sub.add_option("--edge-risk-cost", agent.edge_risk_cost,
                 "RHP: the edge-risk cost at the edge itself (reward units; a drop is -1)")
      ->check(CLI::Range(0.0, 10.0));
}

EvalOptions eval_options_for(const TaskSetArgs& args) {
  EvalOptions options;
  if (!args.config.empty()) options.sim = sim::load_sim_config_file(args.config);
  options.space = sim::parse_action_space_kind(args.action_space);
  if (!args.task_profile.empty())
    options.sim.task = sim::task_profile_defaults(sim::parse_task_profile(args.task_profile));
  if (args.objects != 0) {
    if (args.objects < kMinObjects || args.objects > kMaxObjects)
      throw std::invalid_argument("--objects " + std::to_string(args.objects) +
                                  ": expected an integer in " + std::to_string(kMinObjects) + ".." +
                                  std::to_string(kMaxObjects));
    options.sim.task.min_clutter = args.objects - 1;
    options.sim.task.max_clutter = args.objects - 1;
  }
  if (!args.execution.empty())
    options.sim.execution.mode = sim::parse_execution_mode(args.execution);
  if (!args.cell.empty()) sim::apply_cell_gripper(options.sim, args.cell);
  options.tasks = args.tasks;
  options.seed = args.seed;
  options.threads = args.threads;
  return options;
}

}  // namespace rhp::app
