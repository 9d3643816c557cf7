// `rhp demo`: the main job on its embedded defaults — a handful of random tasks solved by the best
// available agent, with a summary (text + JSON), a per-episode CSV and one video per episode.
#include <filesystem>
#include <fstream>
#include <iostream>

#include "rhp/app/agents.h"
#include "rhp/app/command.h"
#include "rhp/app/evaluation.h"

namespace rhp::app {
namespace {

struct DemoArgs {
  std::string out = "out/demo";
  int tasks = 4;
  std::uint64_t seed = 7;
  std::string planner = "rhp";
};

void setup_demo(CLI::App& sub) {
  auto args = std::make_shared<DemoArgs>();
  sub.add_option("--out", args->out, "output directory for summary, CSV and videos");
  sub.add_option("--tasks", args->tasks, "number of tasks")->check(CLI::Range(1, 100));
  sub.add_option("--seed", args->seed, "task seed");
  sub.add_option("--planner", args->planner, "rhp or none")->check(CLI::IsMember({"none", "rhp"}));
  sub.callback([args]() {
    std::filesystem::create_directories(args->out + "/videos");
    EvalOptions options;
    options.tasks = args->tasks;
    options.seed = args->seed;
    options.video_dir = args->out + "/videos";
    AgentChoice choice;
    choice.planner = args->planner;
    AgentFactory factory;
    try {
      factory = make_agent_factory(choice, options.sim);
    } catch (const std::invalid_argument& e) {
      std::cerr << "demo: " << e.what() << "; running the scripted policy alone\n";
      choice.planner = "none";
      factory = make_agent_factory(choice, options.sim);
    }
    for (const auto space : {sim::ActionSpaceKind::kContinuous, sim::ActionSpaceKind::kDiscrete}) {
      options.space = space;
      options.video_dir = args->out + "/videos/" + sim::to_string(space);
      std::filesystem::create_directories(options.video_dir);
      const EvalSummary summary = run_evaluation(options, factory);
      std::cout << summary.to_text() << "\n";
      const std::string stem = args->out + "/" + sim::to_string(space);
      std::ofstream(stem + "_summary.json") << summary.to_json().dump(2) << "\n";
      write_episode_csv(stem + "_episodes.csv", summary.episodes);
    }
    std::cout << "demo: summaries, CSVs and videos in " << args->out << "/\n";
  });
}

const bool kRegistered =
    register_command({"demo", "Run the demo job on the embedded defaults", &setup_demo});

}  // namespace
}  // namespace rhp::app
