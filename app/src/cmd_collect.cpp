// `rhp collect`: demonstrations of N random tasks — by the kinodynamic RRT, or by RHP guided by a
// heuristic (expert iteration) — into a directory of demonstration files (heuristic/collect.h,
// heuristic/demo_file.h), resumable.
#include <cstdio>
#include <iostream>
#include <memory>
#include <mutex>
#include <string>

#include "rhp/app/agents.h"
#include "rhp/app/cli_options.h"
#include "rhp/app/collect_exchange.h"
#include "rhp/app/command.h"
#include "rhp/app/evaluation.h"
#include "rhp/app/process_group.h"
#include "rhp/heuristic/collect.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/training_config.h"

namespace rhp::app {
namespace {

struct CollectArgs {
  TaskSetArgs task_set;
  std::string out;
  std::string training_config;
  int first = 0;
  int max_expansions = 0;
  double time_limit_s = 0.0;
  int shard_size = 16;
  std::string demonstrator = "rrt";
  std::string heuristic = "scripted";
  int rollouts = 16;
  int horizon = 4;
  std::string view = "observed";
  std::string failed_episodes = "keep";
  bool quiet = false;
};

void setup_collect(CLI::App& sub) {
  auto args = std::make_shared<CollectArgs>();
  add_task_set_options(sub, args->task_set);
  sub.add_option("--out", args->out, "directory of the demonstration files (created if missing)")
      ->required();
  sub.add_option("--first-task", args->first, "index of the first task")
      ->check(CLI::Range(0, 1 << 30));
  sub.add_option("--training-config", args->training_config,
                 "training YAML (its rrt: section; default: the embedded defaults, "
                 "config/training.yaml)");
  sub.add_option("--max-expansions", args->max_expansions,
                 "RRT propagations per task (overrides rrt.max_expansions)")
      ->check(CLI::Range(1, 1000000));
  sub.add_option("--time-limit-s", args->time_limit_s,
                 "RRT wall time per task in seconds (overrides rrt.time_limit_s)")
      ->check(CLI::Range(0.01, 86400.0));
  sub.add_option("--shard-size", args->shard_size, "tasks per demonstration file")
      ->check(CLI::Range(1, 100000));
  sub.add_option("--demonstrator", args->demonstrator,
                 "rrt (the kinodynamic RRT) or rhp (episodes of RHP from the exact state, "
                 "heuristic/rhp_demonstrator.h)")
      ->check(CLI::IsMember({"rrt", "rhp"}));
  sub.add_option("--heuristic", args->heuristic,
                 "rhp demonstrator: the guiding heuristic (scripted, default or a model file)");
  sub.add_option("--rollouts", args->rollouts, "rhp demonstrator: roll-outs per decision (N)")
      ->check(CLI::Range(1, 256));
  sub.add_option("--horizon", args->horizon, "rhp demonstrator: actions per roll-out (H)")
      ->check(CLI::Range(1, 35));
  sub.add_option("--teacher-view", args->view,
                 "rhp demonstrator: observed (plans from noisy observations and nominal priors, "
                 "as the robot does) or exact (plans from the executed world's exact state)")
      ->check(CLI::IsMember({"observed", "exact"}));
  sub.add_option("--failed-episodes", args->failed_episodes,
                 "rhp demonstrator: keep (an episode that drops or times out keeps its steps, "
                 "which train il learns the value of) or drop (only its start state)")
      ->check(CLI::IsMember({"keep", "drop"}));
  sub.add_flag("--quiet", args->quiet, "no progress line");
  sub.callback([args]() {
    const EvalOptions eval = eval_options_for(args->task_set);
    heuristic::CollectOptions options;
    options.sim = eval.sim;
    options.space = eval.space;
    if (!args->training_config.empty())
      options.rrt = heuristic::load_training_config_file(args->training_config).rrt;
    if (args->max_expansions > 0) options.rrt.max_expansions = args->max_expansions;
    if (args->time_limit_s > 0.0) options.rrt.time_limit_s = args->time_limit_s;
    options.demonstrator = heuristic::parse_demonstrator(args->demonstrator);
    options.rhp.rollouts = args->rollouts;
    options.rhp.horizon = args->horizon;
    options.rhp.view = heuristic::parse_teacher_view(args->view);
    options.keep_failed_episodes = args->failed_episodes == "keep";
    if (options.demonstrator == heuristic::Demonstrator::kRhp) {
      // Loaded once here, so that a model that does not fit is refused before any task runs;
      // each worker gets a clone (libtorch at one thread: the workers are one per core).
      std::shared_ptr<const sim::Heuristic> guide =
          make_heuristic(args->heuristic, eval.sim, eval.space);
      if (args->heuristic != "scripted") heuristic::set_inference_threads(1);
      auto clone_mutex = std::make_shared<std::mutex>();
      options.rhp_heuristic = [guide, clone_mutex]() {
        const std::lock_guard<std::mutex> lock(*clone_mutex);
        return guide->clone();
      };
      options.rhp_heuristic_name = args->heuristic;
    }
    options.tasks = eval.tasks;
    options.seed = eval.seed;
    options.first_task = args->first;
    options.threads = threads_per_process(eval.threads);
    options.shard_size = args->shard_size;
    options.out_dir = args->out;
    // Under mpirun each rank solves its share of the shards; rank 0 reports for all of them.
    ProcessGroup& group = process_group();
    if (group.size() > 1) options.partition = collect_partition(group);

    std::unique_ptr<ProgressReporter> reporter;
    const heuristic::CollectSummary summary =
        heuristic::run_collection(options, [&](int done, int pending, int solved) {
          if (!reporter)
            reporter = std::make_unique<ProgressReporter>(
                group.size() > 1 ? "collect, rank 0's share" : "collect", pending,
                !args->quiet && group.primary());
          reporter->update(done, std::to_string(solved) + " solved");
        });
    if (reporter) reporter->finish("this run");
    if (!summary.failures.empty()) set_exit_code(2);  // every rank: the same merged failures
    if (!group.primary()) return;
    std::printf(
        "collect %s, seed %llu, tasks %d..%d (%s profile, %s execution)\n"
        "  solved            %d / %d (%.1f %%)\n"
        "  time per task     median %.2f s, p95 %.2f s (%s wall time)\n"
        "  demo length       median %.1f, mean %.2f actions (%d steps in all)\n"
        "  %-17s median %.0f per task\n"
        "  this run          %d tasks (%d skipped, already in %s), %.1f s, %.2f tasks/min\n",
        sim::to_string(options.space), static_cast<unsigned long long>(options.seed),
        options.first_task, options.first_task + options.tasks - 1,
        sim::to_string(options.sim.task.profile), sim::to_string(options.sim.execution.mode),
        summary.solved, summary.tasks, 100.0 * summary.solve_rate, summary.median_task_s,
        summary.p95_task_s, heuristic::to_string(options.demonstrator), summary.median_demo_steps,
        summary.mean_demo_steps, summary.demo_steps_total,
        options.demonstrator == heuristic::Demonstrator::kRhp ? "roll-outs" : "expansions",
        summary.median_expansions, summary.tasks_this_run, summary.skipped, options.out_dir.c_str(),
        summary.wall_s, summary.tasks_per_minute);
    for (const heuristic::CollectFailure& f : summary.failures)
      std::printf("  task %d failed   %s\n", f.index, f.error.c_str());
    if (!summary.failures.empty()) {
      std::printf("  %zu task(s) failed to build or simulate: not recorded, retried on resume\n",
                  summary.failures.size());
    }
  });
}

const bool kRegistered = register_command(
    {"collect", "Solve random tasks with the kinodynamic RRT (or RHP) and store the demonstrations",
     &setup_collect});

}  // namespace
}  // namespace rhp::app
