// `rhp table1`: the source paper's Table I beside this project's. For each action space, the same
// task set is run by RHP with the learned heuristic (the row Table I reports), the learned policy
// alone, RHP with the scripted heuristic and the scripted policy alone. Written as Markdown (the
// tables) and JSON (every row's whole evaluation summary).
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "rhp/app/agents.h"
#include "rhp/app/cli_options.h"
#include "rhp/app/command.h"
#include "rhp/app/evaluation.h"
#include "rhp/app/process_group.h"
#include "rhp/heuristic/default_models.h"

namespace rhp::app {
namespace {

/// The paper's Table I: RHP with its learned heuristic on 100 random tasks of up to 5 objects.
struct PaperColumn {
  const char* space;
  double success_rate;
  double efficiency_mean;
  double efficiency_std;
};
constexpr PaperColumn kPaper[] = {{"discrete", 0.95, 0.22, 0.02}, {"continuous", 0.97, 0.48, 0.12}};

struct Table1Args {
  TaskSetArgs task_set;
  AgentChoice search;  ///< roll-outs, horizon, planner threads (the heuristic is per row)
  std::string spaces = "both";
  std::string model_continuous = heuristic::kDefaultModelName;
  std::string model_discrete = heuristic::kDefaultModelName;
  int repeats = 1;
  std::string out = "out/table1";
  bool quiet = false;
};

struct RowSpec {
  std::string label;
  std::string heuristic;  ///< "scripted" or a model file
  std::string planner;    ///< "rhp" or "none"
};

/// One action space's task set and the agents run on it.
struct SpacePlan {
  std::string space;
  EvalOptions options;
  std::vector<RowSpec> specs;
};

struct Row {
  std::string space;
  RowSpec spec;
  EvalSummary summary;
};

std::string percent(double rate, int decimals = 0) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(decimals) << rate * 100.0 << "%";
  return out.str();
}

std::string fixed(double value, int decimals) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(decimals) << value;
  return out.str();
}

std::string success_cell(const EvalSummary& s) {
  return percent(s.success_rate, 1) + " [" + percent(s.success_rate_ci95_low, 1) + ", " +
         percent(s.success_rate_ci95_high, 1) + "]";
}

/// Efficiency mean +- the episodes' std; with repeats also +- the std across them.
std::string efficiency_cell(const EvalSummary& s) {
  std::string cell = fixed(s.action_efficiency_mean, 2) + " ± " + fixed(s.action_efficiency_std, 2);
  if (s.repeats.k > 1)
    cell += " (± " + fixed(s.repeats.action_efficiency_mean_std, 3) + " across " +
            std::to_string(s.repeats.k) + " repeats)";
  return cell;
}

std::string markdown(const std::vector<Row>& rows, const Table1Args& args,
                     const EvalOptions& base) {
  std::ostringstream md;
  md << "# Table I\n\n"
     << "## The paper (RHP with its learned heuristic, 100 random tasks of up to 5 objects, at "
        "most 35 actions)\n\n"
     << "| | Discrete | Continuous |\n|---|---|---|\n"
     << "| Success rate | " << percent(kPaper[0].success_rate) << " | "
     << percent(kPaper[1].success_rate) << " |\n"
     << "| Action efficiency | " << fixed(kPaper[0].efficiency_mean, 2) << " ± "
     << fixed(kPaper[0].efficiency_std, 2) << " | " << fixed(kPaper[1].efficiency_mean, 2) << " ± "
     << fixed(kPaper[1].efficiency_std, 2) << " |\n\n";
  md << "## This project\n\n"
     << base.tasks * args.repeats << " tasks per row (seed " << base.seed << ", " << args.repeats
     << " repeat" << (args.repeats == 1 ? "" : "s") << "), task profile "
     << sim::to_string(base.sim.task.profile) << ", " << sim::to_string(base.sim.execution.mode)
     << " execution, at most " << base.sim.reward.max_actions
     << " actions; RHP with N = " << args.search.rollouts << ", H = " << args.search.horizon
     << (args.search.budget_ms > 0.0 ? ", budget " + fixed(args.search.budget_ms, 0) + " ms"
                                     : std::string(", no time budget"))
     << ". Success with its 95% Wilson interval; efficiency (objects / actions over successes) "
        "mean ± the episodes' population std.\n\n";
  // The Table I layout: the RHP-with-learned-heuristic row of each space.
  const Row* headline[2] = {nullptr, nullptr};
  for (const Row& row : rows)
    if (row.spec.planner == "rhp" && row.spec.heuristic != "scripted")
      headline[row.space == "discrete" ? 0 : 1] = &row;
  md << "| RHP, learned heuristic | Discrete | Continuous |\n|---|---|---|\n";
  md << "| Success rate |";
  for (const Row* r : headline)
    md << " " << (r != nullptr ? success_cell(r->summary) : "—") << " |";
  md << "\n| Action efficiency |";
  for (const Row* r : headline)
    md << " " << (r != nullptr ? efficiency_cell(r->summary) : "—") << " |";
  md << "\n\n";
  md << "| Space | Agent | Success [95% CI] | Drops | Timeouts | Efficiency | Actions per "
        "success | Decision p50 / p95 (ms) |\n|---|---|---|---|---|---|---|---|\n";
  for (const Row& row : rows) {
    const EvalSummary& s = row.summary;
    md << "| " << row.space << " | " << row.spec.label << " | " << success_cell(s) << " | "
       << s.drops << " | " << s.timeouts << " | " << efficiency_cell(s) << " | "
       << fixed(s.mean_actions_success, 1) << " | " << fixed(s.decision_ms_p50, 1) << " / "
       << fixed(s.decision_ms_p95, 1) << " |\n";
  }
  md << "\n";
  for (const Row& row : rows)
    if (row.spec.heuristic != "scripted" && row.spec.planner == "rhp")
      md << "Learned heuristic (" << row.space << "): `" << row.spec.heuristic << "`\n\n";
  return md.str();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw std::runtime_error("cannot write '" + path + "'");
}

void setup_table1(CLI::App& sub) {
  auto args = std::make_shared<Table1Args>();
  args->task_set.tasks = 100;
  sub.add_option("--tasks", args->task_set.tasks, "random tasks per row and repeat")
      ->check(CLI::Range(1, 100000));
  sub.add_option("--seed", args->task_set.seed, "task seed (keep it apart from training's)");
  sub.add_option("--threads", args->task_set.threads, "episodes in parallel (0: one per core)")
      ->check(CLI::Range(0, 256));
  sub.add_option("--config", args->task_set.config, "simulation YAML (default: embedded defaults)");
  sub.add_option("--task-profile", args->task_set.task_profile, "hard (the default) or sparse")
      ->check(CLI::IsMember({"hard", "sparse"}));
  sub.add_option("--execution", args->task_set.execution,
                 "perturbed (the default, as the paper's robot sees the world) or exact")
      ->check(CLI::IsMember({"exact", "perturbed"}));
  sub.add_option("--spaces", args->spaces, "both (the default), continuous or discrete")
      ->check(CLI::IsMember({"both", "continuous", "discrete"}));
  sub.add_option("--model-continuous", args->model_continuous,
                 "learned heuristic of the continuous space (default: the shipped model)");
  sub.add_option("--model-discrete", args->model_discrete,
                 "learned heuristic of the discrete space (default: the shipped model)");
  sub.add_option("--rollouts", args->search.rollouts, "RHP roll-outs per decision (N)")
      ->check(CLI::Range(1, 4096));
  sub.add_option("--horizon", args->search.horizon, "RHP actions per roll-out (H)")
      ->check(CLI::Range(1, 64));
  sub.add_option("--planner-threads", args->search.planner_threads,
                 "roll-out worker threads per RHP decision")
      ->check(CLI::Range(1, 64));
  sub.add_option("--budget-ms", args->search.budget_ms, "RHP time budget per decision (0: none)")
      ->check(CLI::Range(0.0, 60000.0));
  add_repeats_option(sub, args->repeats);
  sub.add_option("--out", args->out, "directory of table1.md and table1.json");
  sub.add_flag("--quiet", args->quiet, "no progress lines");
  sub.callback([args]() {
    std::vector<std::string> spaces;
    if (args->spaces == "both" || args->spaces == "discrete") spaces.emplace_back("discrete");
    if (args->spaces == "both" || args->spaces == "continuous") spaces.emplace_back("continuous");
    // Resolve and load every model before the first episode: a missing one fails at once.
    std::vector<SpacePlan> plan;
    for (const std::string& space : spaces) {
      TaskSetArgs task_set = args->task_set;
      task_set.action_space = space;
      EvalOptions options = eval_options_for(task_set);
      options.repeats = args->repeats;
      options.progress = !args->quiet;  // run_evaluation shows it on the primary process only
      const std::string model = heuristic::resolve_model_choice(
          space == "discrete" ? args->model_discrete : args->model_continuous, options.space);
      (void)make_heuristic(model, options.sim, options.space);
      plan.push_back({space,
                      options,
                      {{"RHP, learned heuristic", model, "rhp"},
                       {"learned policy alone", model, "none"},
                       {"RHP, scripted heuristic", "scripted", "rhp"},
                       {"scripted policy alone", "scripted", "none"}}});
    }
    if (process_group().primary()) std::filesystem::create_directories(args->out);
    std::vector<Row> rows;
    ProgressReporter progress("table1", static_cast<int>(plan.size() * 4),
                              !args->quiet && process_group().primary());
    for (const SpacePlan& p : plan) {
      for (const RowSpec& spec : p.specs) {
        AgentChoice choice = args->search;
        choice.action_space = p.options.space;
        choice.heuristic = spec.heuristic;
        choice.planner = spec.planner;
        rows.push_back(
            {p.space, spec, run_evaluation(p.options, make_agent_factory(choice, p.options.sim))});
        progress.update(static_cast<int>(rows.size()),
                        "rows; " + p.space + ", " + spec.label + ": success " +
                            percent(rows.back().summary.success_rate, 1));
      }
    }
    progress.finish("rows");
    // Every rank made every run_evaluation call (they are collective); rank 0 reports.
    if (!process_group().primary()) return;
    const EvalOptions& base = plan.back().options;  // the spaces differ in their space only
    const std::string md = markdown(rows, *args, base);
    nlohmann::json j;
    nlohmann::json paper = nlohmann::json::object();
    for (const PaperColumn& c : kPaper)
      paper[c.space] = {{"success_rate", c.success_rate},
                        {"action_efficiency_mean", c.efficiency_mean},
                        {"action_efficiency_std", c.efficiency_std},
                        {"tasks", 100}};
    j["paper"] = paper;
    j["settings"] = {{"tasks", args->task_set.tasks},
                     {"repeats", args->repeats},
                     {"seed", args->task_set.seed},
                     {"task_profile", sim::to_string(base.sim.task.profile)},
                     {"execution", sim::to_string(base.sim.execution.mode)},
                     {"max_actions", base.sim.reward.max_actions},
                     {"rollouts", args->search.rollouts},
                     {"horizon", args->search.horizon},
                     {"planner_threads", args->search.planner_threads},
                     {"budget_ms", args->search.budget_ms}};
    nlohmann::json out_rows = nlohmann::json::array();
    for (const Row& row : rows)
      out_rows.push_back({{"space", row.space},
                          {"agent", row.spec.label},
                          {"heuristic", row.spec.heuristic},
                          {"planner", row.spec.planner},
                          {"summary", row.summary.to_json()}});
    j["rows"] = out_rows;
    write_text(args->out + "/table1.md", md);
    write_text(args->out + "/table1.json", j.dump(2) + "\n");
    std::cout << md << "table1: " << args->out << "/table1.md, " << args->out << "/table1.json\n";
  });
}

const bool kRegistered = register_command(
    {"table1",
     "The paper's Table I beside this project's: learned and scripted heuristics, alone "
     "and inside RHP, in both action spaces",
     &setup_table1});

}  // namespace
}  // namespace rhp::app
