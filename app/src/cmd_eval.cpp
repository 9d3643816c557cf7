// `rhp eval`: evaluate a heuristic (alone or inside RHP) on N random tasks.
#include <filesystem>
#include <fstream>
#include <iostream>

#include "rhp/app/agents.h"
#include "rhp/app/command.h"
#include "rhp/app/evaluation.h"

namespace rhp::app {
namespace {

struct EvalArgs {
  std::string action_space = "continuous";
  AgentChoice agent;
  int tasks = 100;
  std::uint64_t seed = 1;
  int first = 0;
  int threads = 0;
  std::string config;
  std::string json;
  std::string csv;
  std::string video;
  std::string replay;
  bool quiet = false;
};

void setup_eval(CLI::App& sub) {
  auto args = std::make_shared<EvalArgs>();
  sub.add_option("--action-space", args->action_space, "discrete or continuous")
      ->check(CLI::IsMember({"discrete", "continuous"}));
  sub.add_option("--heuristic", args->agent.heuristic, "scripted, or a model file");
  sub.add_option("--planner", args->agent.planner, "none (the policy alone) or rhp")
      ->check(CLI::IsMember({"none", "rhp"}));
  sub.add_option("--budget-ms", args->agent.budget_ms, "RHP time budget per decision (0: none)")
      ->check(CLI::Range(0.0, 60000.0));
  sub.add_option("--rollouts", args->agent.rollouts, "RHP roll-outs per decision")
      ->check(CLI::Range(1, 4096));
  sub.add_option("--horizon", args->agent.horizon, "RHP actions per roll-out")
      ->check(CLI::Range(1, 64));
  sub.add_option("--planner-threads", args->agent.planner_threads,
                 "roll-out worker threads per RHP decision (episodes still run in parallel)")
      ->check(CLI::Range(1, 64));
  sub.add_option("--tasks", args->tasks, "number of random tasks")->check(CLI::Range(1, 100000));
  sub.add_option("--seed", args->seed, "task seed");
  sub.add_option("--first-task", args->first, "index of the first task")
      ->check(CLI::Range(0, 1 << 30));
  sub.add_option("--threads", args->threads, "episodes in parallel (0: one per core)")
      ->check(CLI::Range(0, 256));
  sub.add_option("--config", args->config, "simulation YAML (default: embedded defaults)");
  sub.add_option("--json", args->json, "write the summary as JSON");
  sub.add_option("--csv", args->csv, "write one CSV row per episode");
  sub.add_option("--video", args->video, "write one video per episode into this directory");
  sub.add_option("--replay", args->replay,
                 "run the tasks of this file (one task JSON per line) instead of random ones");
  sub.add_flag("--quiet", args->quiet, "no progress line");
  sub.callback([args]() {
    EvalOptions options;
    if (!args->config.empty()) options.sim = sim::load_sim_config_file(args->config);
    options.space = sim::parse_action_space_kind(args->action_space);
    options.tasks = args->tasks;
    options.seed = args->seed;
    options.first_task_index = args->first;
    options.threads = args->threads;
    options.video_dir = args->video;
    if (!args->replay.empty()) options.replay = read_task_file(args->replay);
    options.progress = !args->quiet;
    if (!options.video_dir.empty()) std::filesystem::create_directories(options.video_dir);
    const AgentFactory factory = make_agent_factory(args->agent, options.sim);
    const EvalSummary summary = run_evaluation(options, factory);
    std::cout << summary.to_text();
    if (!args->json.empty()) {
      std::ofstream out(args->json);
      out << summary.to_json().dump(2) << "\n";
      if (!out) throw std::runtime_error("cannot write JSON file '" + args->json + "'");
    }
    if (!args->csv.empty()) write_episode_csv(args->csv, summary.episodes);
  });
}

const bool kRegistered = register_command(
    {"eval", "Evaluate a heuristic, alone or inside RHP, on random tasks", &setup_eval});

}  // namespace
}  // namespace rhp::app
