// `rhp eval`: evaluate a heuristic (alone or inside RHP) on N random tasks.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <stdexcept>

#include "rhp/app/agents.h"
#include "rhp/app/cli_options.h"
#include "rhp/app/command.h"
#include "rhp/app/evaluation.h"
#include "rhp/app/process_group.h"

namespace rhp::app {
namespace {

struct EvalArgs {
  TaskSetArgs task_set;
  AgentChoice agent;
  int first = 0;
  int repeats = 1;
  std::string json;
  std::string csv;
  std::string video;
  std::string replay;
  bool quiet = false;
};

void setup_eval(CLI::App& sub) {
  auto args = std::make_shared<EvalArgs>();
  add_task_set_options(sub, args->task_set);
  add_search_options(sub, args->agent);
  sub.add_option("--planner", args->agent.planner, "none (the policy alone) or rhp")
      ->check(CLI::IsMember({"none", "rhp"}));
  sub.add_option("--budget-ms", args->agent.budget_ms, "RHP time budget per decision (0: none)")
      ->check(CLI::Range(0.0, 60000.0));
  sub.add_option("--first-task", args->first, "index of the first task")
      ->check(CLI::Range(0, 1 << 30));
  add_repeats_option(sub, args->repeats);
  sub.add_option("--json", args->json, "write the summary as JSON");
  sub.add_option("--csv", args->csv, "write one CSV row per episode");
  sub.add_option("--video", args->video, "write one video per episode into this directory");
  sub.add_option("--replay", args->replay,
                 "run the tasks of this file (one task JSON per line) instead of random ones");
  sub.add_flag("--quiet", args->quiet, "no progress line");
  sub.callback([args]() {
    EvalOptions options = eval_options_for(args->task_set);
    options.first_task_index = args->first;
    options.repeats = args->repeats;
    if (!args->replay.empty() && args->repeats != 1)
      throw std::invalid_argument("--repeats must be 1 with --replay (a task file is one set)");
    options.video_dir = args->video;
    if (!args->replay.empty()) options.replay = read_task_file(args->replay);
    options.progress = !args->quiet;
    if (!options.video_dir.empty()) std::filesystem::create_directories(options.video_dir);
    args->agent.action_space = options.space;
    const AgentFactory factory = make_agent_factory(args->agent, options.sim);
    const EvalSummary summary = run_evaluation(options, factory);
    if (!process_group().primary()) return;  // under mpirun rank 0 reports for every rank
    std::cout << summary.to_text();
    if (!args->json.empty()) {
      std::ofstream out(args->json);
      nlohmann::json j = summary.to_json();
      j["seed"] = options.seed;
      j["first_task"] = options.first_task_index;
      j["task_profile"] = sim::to_string(options.sim.task.profile);
      j["objects"] = args->task_set.objects;  // 0: as the task profile draws it
      j["execution"] = sim::to_string(options.sim.execution.mode);
      out << j.dump(2) << "\n";
      if (!out) throw std::runtime_error("cannot write JSON file '" + args->json + "'");
    }
    if (!args->csv.empty()) write_episode_csv(args->csv, summary.episodes);
  });
}

const bool kRegistered = register_command(
    {"eval", "Evaluate a heuristic, alone or inside RHP, on random tasks", &setup_eval});

}  // namespace
}  // namespace rhp::app
