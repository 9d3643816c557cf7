// `rhp demo`: the main job on its embedded defaults — rhpd against the virtual cell. It starts
// `rhp virtual-cell` (the arm's CiA 402 drives and a table world following them, perturbed from
// the planner's model, and the cell's camera rendering it) on a loopback CAN bus and `rhpd` on
// the shipped cell file, which sees the objects through marker perception on the camera's frames
// (the cell's scene service gives the task's catalogue, lay-out and, for the report, the truth),
// has the daemon solve a few tasks through the whole stack (scene, executive, anytime planner, arm
// over CAN), stops it with SIGTERM, runs `rhp eval` on the same tasks for comparison, and writes:
//   <out>/summary.json     tasks, successes, success_rate, eval_success_rate, idle_fraction,
//                          planner_misses, loop_p99_us, overruns, and more
//   <out>/rhpd_summary.json, <out>/rhpd.log, <out>/virtual_cell.log
//   <out>/videos/task_<k>.avi   the cell after each action, the decision's roll-outs drawn over it
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <thread>

#include "rhp/app/agents.h"
#include "rhp/app/closed_loop.h"
#include "rhp/app/command.h"
#include "rhp/app/daemon_config.h"
#include "rhp/app/evaluation.h"
#include "rhp/config/reader.h"
#include "rhp/sim/config.h"

namespace rhp::app {
namespace {

struct DemoArgs {
  std::string out = "out/demo";
  std::string cell = config::default_config_dir() + "/cell.yaml";
  int tasks = 3;
  int seed = 7;
  /// "camera" (the default: perception on the virtual cell's camera) or "ground-truth" (the
  /// cell's own observer), for comparing the two on the same tasks.
  std::string observation = "camera";
};

int run_demo(const DemoArgs& args) {
  const DaemonSettings settings = load_daemon_settings(args.cell);
  ClosedLoopOptions o;
  o.out_dir = args.out;
  o.cell = args.cell;
  o.tasks = args.tasks;
  o.seed = args.seed;
  o.observation = args.observation;
  o.videos = true;
  o.label = "demo";
  const auto demo_start = std::chrono::steady_clock::now();
  const bool tty = isatty(2) != 0;
  int last_task = -1;
  int last_printed = -1;
  o.progress = [&](int k, int actions, const nlohmann::json& s) {
    if (k != last_task) {  // a new task: a new progress line
      if (last_task >= 0 && tty) std::cerr << "\n";
      last_task = k;
      last_printed = -1;
    }
    if (actions == last_printed) return;  // one progress line per action, overwritten on a tty
    last_printed = actions;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - demo_start).count();
    const int done = s["tasks"].value("started", 0) - (s["tasks"]["current"].is_null() ? 0 : 1);
    const double eta = done > 0 ? elapsed / done * (args.tasks - done) : 0.0;
    std::cerr << (tty ? "\r" : "") << "demo: task " << k + 1 << "/" << args.tasks << "  action "
              << actions << "  " << std::fixed << std::setprecision(0) << elapsed << " s elapsed"
              << (done > 0 ? ", ETA " + std::to_string(static_cast<int>(eta)) + " s" : "")
              << (tty ? "      " : "\n") << std::flush;
  };
  std::cout << "demo: rhpd against the virtual cell, " << args.tasks << " tasks (seed " << args.seed
            << "), objects seen through the " << args.observation << "\n";
  const ClosedLoopResult run = run_closed_loop(o);
  if (tty) std::cerr << "\n";
  for (std::size_t k = 0; k < run.tasks.size(); ++k)
    std::cout << "  task " << k << ": " << run.tasks[k].value("outcome", "?") << " after "
              << run.tasks[k].value("actions", 0) << " actions\n";
  const int daemon_exit = run.rhpd_exit;
  if (daemon_exit != 0) {
    std::cerr << "demo: rhpd exited " << daemon_exit << " after SIGTERM; see " << args.out
              << "/rhpd.log\n";
  }
  const nlohmann::json& daemon_summary = run.summary;

  // The same tasks through `rhp eval` (perturbed execution, the cell's heuristic, N and H).
  EvalOptions eval;
  sim::apply_cell_gripper(eval.sim, args.cell);
  eval.space = sim::parse_action_space_kind(settings.planner.action_space);
  eval.tasks = args.tasks;
  eval.seed = static_cast<std::uint64_t>(args.seed);
  eval.progress = false;
  AgentChoice choice;
  choice.heuristic = settings.planner.heuristic;
  choice.planner = "rhp";
  choice.budget_ms = 0.0;  // rhp eval's own default: one wave of N roll-outs per decision
  choice.rollouts = settings.planner.rollouts;
  choice.horizon = settings.planner.horizon;
  choice.planner_threads = settings.executive.planner.threads;
  const EvalSummary eval_summary = run_evaluation(eval, make_agent_factory(choice, eval.sim));

  const nlohmann::json& tasks = daemon_summary["tasks"];
  const int successes = tasks.value("succeeded", 0);
  nlohmann::json summary = {
      {"tasks", args.tasks},
      {"successes", successes},
      {"success_rate", static_cast<double>(successes) / args.tasks},
      {"eval_success_rate", eval_summary.success_rate},
      {"eval_successes", eval_summary.successes},
      {"dropped", tasks.value("dropped", 0)},
      {"timed_out", tasks.value("timed_out", 0)},
      {"aborted", tasks.value("aborted", 0)},
      {"idle_fraction", daemon_summary["motion"].value("idle_fraction", 0.0)},
      {"planner_decisions", daemon_summary["planner"].value("decisions", 0)},
      {"planner_misses", daemon_summary["planner"].value("misses", 0)},
      {"mean_decision_ms", daemon_summary["planner"].value("mean_decision_ms", 0.0)},
      {"loop_p99_us", daemon_summary["loop"].value("wake_p99_us", 0.0)},
      {"observation", args.observation},
      {"perception", daemon_summary["perception"]},
      {"loop_max_us", daemon_summary["loop"].value("wake_max_us", 0.0)},
      {"overruns", daemon_summary["loop"].value("overruns", 0)},
      {"ready_ms", daemon_summary.value("ready_ms", -1.0)},
      {"rss_kib", daemon_summary["process"].value("rss_kib", -1L)},
      {"rhpd_exit", daemon_exit},
      {"seed", args.seed},
      {"action_space", settings.planner.action_space},
      {"lead_ms", static_cast<double>(settings.executive.executive.lead_ns) / 1e6}};
  std::ofstream(args.out + "/summary.json") << summary.dump(2) << "\n";
  std::cout << "demo: " << successes << "/" << args.tasks
            << " tasks solved through rhpd (rhp eval: " << eval_summary.successes << "/"
            << args.tasks << "); idle " << std::setprecision(3)
            << summary["idle_fraction"].get<double>() << " of the moving time; "
            << summary["planner_misses"] << " planner misses of " << summary["planner_decisions"]
            << " decisions; loop wake-up p99 " << summary["loop_p99_us"] << " us, "
            << summary["overruns"] << " overruns\n"
            << "demo: summary in " << args.out << "/summary.json, videos in " << args.out
            << "/videos/\n";
  return daemon_exit == 0 ? 0 : 1;
}

void setup_demo(CLI::App& sub) {
  auto args = std::make_shared<DemoArgs>();
  sub.add_option("--out", args->out, "output directory (summary, logs, videos)");
  sub.add_option("--tasks", args->tasks, "number of tasks")->check(CLI::Range(1, 100));
  sub.add_option("--seed", args->seed, "task seed (the virtual cell's tasks, rhpd's decisions)")
      ->check(CLI::Range(0, 1 << 30));
  sub.add_option("--observation", args->observation,
                 "camera: perception on the virtual cell's camera; ground-truth: the cell's "
                 "own observer (to compare the two on the same tasks)")
      ->check(CLI::IsMember({"camera", "ground-truth"}));
  sub.add_option("--cell", args->cell, "cell file (default: the shipped config/cell.yaml)");
  sub.callback([args]() {
    try {
      set_exit_code(run_demo(*args));
    } catch (const std::exception& e) {
      std::cerr << "demo: " << e.what() << "\n";
      set_exit_code(1);
    }
  });
}

const bool kRegistered = register_command(
    {"demo", "The demo job: rhpd against the virtual cell on a few tasks, beside rhp eval",
     &setup_demo});

}  // namespace
}  // namespace rhp::app
