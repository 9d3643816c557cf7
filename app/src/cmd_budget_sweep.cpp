// `rhp budget-sweep`: success rate, action efficiency and decision time of RHP against its time
// budget per decision, over one task set, with the policy alone as the reference. Writes a CSV
// (one row per budget) and a PNG plot (three panels), the basis of latency-budget tuning.
//
// Budget 0 ("none") means no deadline: a count-limited search of exactly N roll-outs. A budget
// B > 0 runs waves of N roll-outs until B ms have passed (anytime), so it may use fewer roll-outs
// than N (small B) or many more (large B).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <utility>

#include "rhp/app/agents.h"
#include "rhp/app/cli_options.h"
#include "rhp/app/command.h"
#include "rhp/app/evaluation.h"
#include "rhp/app/plot_panel.h"
#include "rhp/app/process_group.h"

namespace rhp::app {
namespace {

struct SweepArgs {
  TaskSetArgs task_set;
  AgentChoice agent;
  std::vector<double> budgets_ms = {10, 25, 50, 100, 200, 0};
  std::string csv = "budget_sweep.csv";
  std::string png = "budget_sweep.png";
  bool no_baseline = false;
  bool quiet = false;
};

struct Row {
  std::string label;
  double budget_ms = 0.0;  ///< 0: none; -1: the policy alone
  EvalSummary summary;
  double mean_rollouts = 0.0;
};

/// Shared counters of one sweep, fed by every agent of every worker.
struct SweepCounters {
  std::mutex mutex;
  ProgressReporter* progress = nullptr;
  double done_units = 0.0;
  double unit_per_episode = 1.0;
  std::string detail;
  std::atomic<long long> decisions{0};
  std::atomic<long long> rollouts{0};
};

/// Decisions and roll-outs summed over the ranks of the process group (collective); the primary's
/// sums are complete, the other ranks' are their own.
std::pair<long long, long long> decisions_and_rollouts(const SweepCounters& counters) {
  ProcessGroup& group = process_group();
  if (group.size() == 1) return {counters.decisions.load(), counters.rollouts.load()};
  ByteWriter mine;
  mine.put<long long>(counters.decisions.load());
  mine.put<long long>(counters.rollouts.load());
  long long decisions = 0;
  long long rollouts = 0;
  for (const std::string& share : group.gather(mine.bytes())) {
    ByteReader in(share);
    decisions += in.get<long long>();
    rollouts += in.get<long long>();
  }
  return {decisions, rollouts};
}

/// Forwards to an agent and counts decisions, roll-outs and started episodes (for progress).
class CountingAgent final : public sim::Agent {
 public:
  CountingAgent(std::unique_ptr<sim::Agent> inner, SweepCounters& counters)
      : inner_(std::move(inner)), counters_(counters) {}
  std::string name() const override { return inner_->name(); }
  sim::Decision decide(const sim::Observation& observation, const sim::ActionSpace& space,
                       std::uint64_t seed, int decision_index) override {
    if (decision_index == 0) {
      std::lock_guard<std::mutex> lock(counters_.mutex);
      counters_.done_units += counters_.unit_per_episode;
      if (counters_.progress != nullptr)
        counters_.progress->update(static_cast<int>(counters_.done_units), counters_.detail);
    }
    const sim::Decision d = inner_->decide(observation, space, seed, decision_index);
    counters_.decisions.fetch_add(1);
    counters_.rollouts.fetch_add(d.rollouts);
    return d;
  }

 private:
  std::unique_ptr<sim::Agent> inner_;
  SweepCounters& counters_;
};

std::string budget_label(double budget_ms) {
  if (budget_ms < 0.0) return "policy";
  if (budget_ms == 0.0) return "none";
  std::ostringstream out;
  out << budget_ms << " ms";
  return out.str();
}

void write_csv(const std::string& path, const std::vector<Row>& rows, const SweepArgs& args) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write CSV file '" + path + "'");
  out << "label,budget_ms,action_space,rollouts,horizon,planner_threads,tasks,seed,success_rate,"
         "successes,drops,timeouts,efficiency_mean,efficiency_std,mean_actions,"
         "decision_ms_p50,decision_ms_p95,mean_rollouts_per_decision,wall_s\n";
  out << std::setprecision(6);
  for (const Row& r : rows) {
    const EvalSummary& s = r.summary;
    out << r.label << "," << r.budget_ms << "," << args.task_set.action_space << ","
        << args.agent.rollouts << "," << args.agent.horizon << "," << args.agent.planner_threads
        << "," << s.tasks << "," << args.task_set.seed << "," << s.success_rate << ","
        << s.successes << "," << s.drops << "," << s.timeouts << "," << s.action_efficiency_mean
        << "," << s.action_efficiency_std << "," << s.mean_actions << "," << s.decision_ms_p50
        << "," << s.decision_ms_p95 << "," << r.mean_rollouts << "," << s.wall_s << "\n";
  }
  if (!out) throw std::runtime_error("error writing CSV file '" + path + "'");
}

void write_png(const std::string& path, const std::vector<Row>& rows, const SweepArgs& args) {
  std::vector<const Row*> rhp_rows;
  const Row* baseline = nullptr;
  for (const Row& r : rows) {
    if (r.budget_ms < 0.0)
      baseline = &r;
    else
      rhp_rows.push_back(&r);
  }
  std::vector<std::string> labels;
  PlotSeries success{"RHP", cv::Scalar(200, 80, 0), {}, {}};
  PlotSeries efficiency{"RHP (mean +- std)", cv::Scalar(200, 80, 0), {}, {}};
  PlotSeries p50{"p50", cv::Scalar(200, 80, 0), {}, {}};
  PlotSeries p95{"p95", cv::Scalar(0, 0, 200), {}, {}};
  PlotSeries budget{"budget (none: 0)", cv::Scalar(0, 150, 0), {}, {}};
  double max_ms = 1.0;
  double max_eff = 0.1;
  for (const Row* r : rhp_rows) {
    labels.push_back(r->budget_ms == 0.0 ? "none" : budget_label(r->budget_ms));
    success.values.push_back(100.0 * r->summary.success_rate);
    efficiency.values.push_back(r->summary.action_efficiency_mean);
    efficiency.errors.push_back(r->summary.action_efficiency_std);
    p50.values.push_back(r->summary.decision_ms_p50);
    p95.values.push_back(r->summary.decision_ms_p95);
    budget.values.push_back(r->budget_ms);
    max_ms = std::max({max_ms, r->summary.decision_ms_p95, r->budget_ms});
    max_eff =
        std::max(max_eff, r->summary.action_efficiency_mean + r->summary.action_efficiency_std);
  }
  if (baseline != nullptr) max_eff = std::max(max_eff, baseline->summary.action_efficiency_mean);
  const int w = 460;
  const int h = 340;
  cv::Mat img(h + 40, 3 * w, CV_8UC3, cv::Scalar(255, 255, 255));
  std::ostringstream header;
  header << "rhp budget-sweep: " << args.task_set.action_space << " actions, "
         << args.task_set.tasks << " tasks (seed " << args.task_set.seed
         << "), N=" << args.agent.rollouts << " H=" << args.agent.horizon << ", "
         << args.agent.planner_threads << " planner thread(s); 'none' = N roll-outs, no deadline";
  cv::putText(img, header.str(), {10, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  const std::string ref = baseline != nullptr ? "policy alone" : "";
  draw_panel(img, {0, 40, w, h}, "Success rate", "%", labels, {success}, 0.0, 100.0, ref,
             baseline != nullptr ? 100.0 * baseline->summary.success_rate : 0.0, true);
  draw_panel(img, {w, 40, w, h}, "Action efficiency (objects / actions)", "", labels, {efficiency},
             0.0, std::ceil(max_eff * 10.0) / 10.0, ref,
             baseline != nullptr ? baseline->summary.action_efficiency_mean : 0.0);
  draw_panel(img, {2 * w, 40, w, h}, "Decision time", "ms", labels, {p50, p95, budget}, 0.0,
             std::ceil(max_ms * 1.1 / 10.0) * 10.0, "", 0.0);
  if (!cv::imwrite(path, img)) throw std::runtime_error("cannot write PNG file '" + path + "'");
}

void setup_budget_sweep(CLI::App& sub) {
  auto args = std::make_shared<SweepArgs>();
  add_task_set_options(sub, args->task_set);
  add_search_options(sub, args->agent);
  sub.add_option("--budgets", args->budgets_ms, "budgets per decision in ms (0: no deadline)")
      ->delimiter(',')
      ->check(CLI::Range(0.0, 60000.0));
  sub.add_option("--csv", args->csv, "CSV output, one row per budget");
  sub.add_option("--png", args->png, "PNG plot output");
  sub.add_flag("--no-baseline", args->no_baseline, "skip the policy-alone reference run");
  sub.add_flag("--quiet", args->quiet, "no progress line");
  sub.callback([args]() {
    EvalOptions options = eval_options_for(args->task_set);
    options.progress = false;

    std::vector<double> budgets = args->budgets_ms;
    if (!args->no_baseline) budgets.insert(budgets.begin(), -1.0);
    // Progress in cost units: an episode under budget B weighs about B ms per decision; a run
    // without deadline or the policy alone weighs like a small budget.
    auto weight = [](double b) { return b > 0.0 ? b : (b == 0.0 ? 30.0 : 1.0); };
    double total_units = 0.0;
    for (double b : budgets) total_units += weight(b) * options.tasks;
    // Under mpirun the primary sees its own share of the episodes, about 1 / size of them.
    ProcessGroup& group = process_group();
    const double scale = 100000.0 * group.size() / std::max(total_units, 1.0);
    ProgressReporter progress("budget-sweep", 100000, !args->quiet && group.primary());
    SweepCounters counters;
    counters.progress = &progress;

    std::vector<Row> rows;
    for (double b : budgets) {
      AgentChoice choice = args->agent;
      choice.planner = b < 0.0 ? "none" : "rhp";
      choice.budget_ms = std::max(b, 0.0);
      choice.action_space = options.space;
      const AgentFactory inner = make_agent_factory(choice, options.sim);
      counters.decisions = 0;
      counters.rollouts = 0;
      {
        std::lock_guard<std::mutex> lock(counters.mutex);
        counters.unit_per_episode = weight(b) * scale;
        counters.detail = "budget " + budget_label(b);
      }
      const AgentFactory factory = [&inner, &counters]() -> std::unique_ptr<sim::Agent> {
        return std::make_unique<CountingAgent>(inner(), counters);
      };
      Row row;
      row.label = budget_label(b);
      row.budget_ms = b;
      row.summary = run_evaluation(options, factory);
      row.summary.episodes.clear();
      const auto [decisions, rollouts] = decisions_and_rollouts(counters);
      row.mean_rollouts =
          decisions > 0 ? static_cast<double>(rollouts) / static_cast<double>(decisions) : 0.0;
      rows.push_back(std::move(row));
    }
    progress.finish(std::to_string(rows.size()) + " runs");
    if (!group.primary()) return;  // under mpirun rank 0 reports for every rank

    std::cout << std::fixed << std::setprecision(3) << "budget      success  eff(mean+-std)   "
              << "decision p50/p95 ms   roll-outs/decision\n";
    for (const Row& r : rows) {
      std::cout << std::left << std::setw(10) << r.label << std::right << std::setw(8)
                << 100.0 * r.summary.success_rate << "%  " << r.summary.action_efficiency_mean
                << " +- " << r.summary.action_efficiency_std << "   " << std::setw(8)
                << r.summary.decision_ms_p50 << " / " << std::setw(8) << r.summary.decision_ms_p95
                << "   " << std::setw(8) << r.mean_rollouts << "\n";
    }
    write_csv(args->csv, rows, *args);
    write_png(args->png, rows, *args);
    std::cout << "wrote " << args->csv << " and " << args->png << "\n";
  });
}

const bool kRegistered = register_command(
    {"budget-sweep", "RHP success, efficiency and decision time against the time budget",
     &setup_budget_sweep});

}  // namespace
}  // namespace rhp::app
