// `rhp tune-budget SESSION`: tuned on a recorded session instead, without the arm: every executed
// decision planned again with the work each candidate would have left it, its action scored by
// roll-outs, the recorded timeline moved to the candidate's search times (app/session_tuning.h);
// the same three files, with decision quality in place of the success rate.
//
// `rhp tune-budget --tasks N`: the latency budgets of rhpd tuned on the whole runtime. For each
// candidate planner budget (executive.replan_budget_ms: the decisions planned from the observed
// scene) and ask-ahead lead (executive.lead_ms: decisions due this long before the executing
// action ends, so the lead decides how much of an action's time the next decision may search),
// it runs the same N tasks through rhpd against the virtual cell (app/closed_loop.h) and
// measures the success, the actions per success, planner misses (an action boundary with no
// decision ready), late decisions, the arm's idle fraction, and the end-to-end latency from the
// camera frame a decision was planned on to the first setpoint of its action (best, p50, p99,
// worst, from the session's stage histograms, app/stage_timing.h). It writes
//   <out>/tune_budget.csv    one row per candidate
//   <out>/tune_budget.json   the candidates, the recommendation and why
//   <out>/tune_budget.png    success, idle fraction and end-to-end p99 against the budget
// and recommends the cheapest candidate whose success rate is within --tolerance of the best and
// whose planner misses stay at most --max-miss-rate of its decisions: the knee of the quality
// against budget curve. Cheapest: the smallest budget, then the largest lead (the least search).
// --confirm-tasks M then runs the recommendation live on M tasks it was not tuned on and says
// whether the prediction held: success within --tolerance of the tuned rate and end-to-end p50
// latency within --latency-tolerance (10%) of the tuned p50; the JSON's `confirmation` says
// which, and the exit code is 3 when it did not hold.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "rhp/app/closed_loop.h"
#include "rhp/app/command.h"
#include "rhp/app/plot_panel.h"
#include "rhp/app/session_tuning.h"
#include "rhp/config/reader.h"

namespace rhp::app {
namespace {

struct TuneArgs {
  std::string out = "out/tune_budget";
  std::string cell = config::default_config_dir() + "/cell.yaml";
  std::string session;  ///< tune on this recorded session instead of live tasks
  int eval_rollouts = 32;
  int tasks = 0;
  int seed = 7;
  std::vector<double> budgets_ms = {60, 150, 300};
  std::vector<double> leads_ms = {50, 100, 200};
  double tolerance = -1.0;  ///< -1: the mode's default (0.1 success rate; 0.05 value)
  double max_miss_rate = 0.05;
  std::string observation = "camera";
  int confirm_tasks = 0;           ///< a live run of the recommendation on this many fresh tasks
  int confirm_seed = -1;           ///< their seed (-1: seed + 1000, tasks the tuning never saw)
  double latency_tolerance = 0.1;  ///< the confirmation's end-to-end p50 within this share
};

struct Candidate {
  double budget_ms = 0.0;
  double lead_ms = 0.0;
  int tasks = 0;
  int successes = 0;
  double mean_actions = 0.0;  ///< per success
  int dropped = 0;
  int timed_out = 0;
  int aborted = 0;
  std::uint64_t decisions = 0;
  std::uint64_t misses = 0;
  std::uint64_t late = 0;
  double idle_fraction = 0.0;
  double mean_decision_ms = 0.0;
  std::size_t latency_samples = 0;
  double e2e_best_ms = 0.0;
  double e2e_p50_ms = 0.0;
  double e2e_p99_ms = 0.0;
  double e2e_worst_ms = 0.0;
  double wall_s = 0.0;

  [[nodiscard]] double success_rate() const {
    return tasks > 0 ? static_cast<double>(successes) / tasks : 0.0;
  }
  [[nodiscard]] double miss_rate() const {
    return decisions > 0 ? static_cast<double>(misses) / static_cast<double>(decisions) : 0.0;
  }
};

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

Candidate measure(const TuneArgs& args, double budget_ms, double lead_ms, int index, int total,
                  std::chrono::steady_clock::time_point start) {
  ClosedLoopOptions o;
  o.out_dir = args.out + "/budget_" + number(budget_ms) + "_lead_" + number(lead_ms);
  o.cell = args.cell;
  o.tasks = args.tasks;
  o.seed = args.seed;
  o.observation = args.observation;
  o.rhpd_args = {"--replan-budget-ms", number(budget_ms), "--lead-ms", number(lead_ms)};
  o.label = "tune-budget (budget " + number(budget_ms) + " ms, lead " + number(lead_ms) + " ms)";
  int shown_task = -1;
  o.progress = [&](int k, int, const nlohmann::json&) {
    if (k == shown_task) return;
    shown_task = k;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const int done = index * args.tasks + k;
    const int all = total * args.tasks;
    std::cerr << "tune-budget: candidate " << index + 1 << "/" << total << " (budget " << budget_ms
              << " ms, lead " << lead_ms << " ms) task " << k + 1 << "/" << args.tasks << ", "
              << std::fixed << std::setprecision(0) << elapsed << " s elapsed";
    if (done > 0) std::cerr << ", ETA " << elapsed / done * (all - done) << " s";
    std::cerr << std::defaultfloat << std::setprecision(6) << "\n";
  };
  const ClosedLoopResult run = run_closed_loop(o);
  Candidate c;
  c.budget_ms = budget_ms;
  c.lead_ms = lead_ms;
  c.tasks = static_cast<int>(run.tasks.size());
  int actions_of_successes = 0;
  for (const nlohmann::json& t : run.tasks) {
    const std::string outcome = t.value("outcome", "");
    if (outcome == "success") {
      ++c.successes;
      actions_of_successes += t.value("actions", 0);
    } else if (outcome == "dropped") {
      ++c.dropped;
    } else if (outcome == "timeout") {
      ++c.timed_out;
    } else {
      ++c.aborted;
    }
  }
  c.mean_actions = c.successes > 0 ? static_cast<double>(actions_of_successes) / c.successes : 0.0;
  const nlohmann::json& planner = run.summary["planner"];
  c.decisions = planner.value("decisions", std::uint64_t{0});
  c.misses = planner.value("misses", std::uint64_t{0});
  c.late = planner.value("late_decisions", std::uint64_t{0});
  c.mean_decision_ms = planner.value("mean_decision_ms", 0.0);
  c.idle_fraction = run.summary["motion"].value("idle_fraction", 0.0);
  const nlohmann::json& e2e = run.summary["stages"]["end_to_end"];
  c.latency_samples = e2e.value("count", std::size_t{0});
  c.e2e_best_ms = e2e.value("min_ns", 0.0) / 1e6;
  c.e2e_p50_ms = e2e.value("p50_ns", 0.0) / 1e6;
  c.e2e_p99_ms = e2e.value("p99_ns", 0.0) / 1e6;
  c.e2e_worst_ms = e2e.value("max_ns", 0.0) / 1e6;
  c.wall_s = run.wall_s;
  return c;
}

nlohmann::json to_json(const Candidate& c) {
  return {{"budget_ms", c.budget_ms},
          {"lead_ms", c.lead_ms},
          {"tasks", c.tasks},
          {"successes", c.successes},
          {"success_rate", c.success_rate()},
          {"mean_actions", c.mean_actions},
          {"dropped", c.dropped},
          {"timed_out", c.timed_out},
          {"aborted", c.aborted},
          {"decisions", c.decisions},
          {"planner_misses", c.misses},
          {"miss_rate", c.miss_rate()},
          {"late_decisions", c.late},
          {"idle_fraction", c.idle_fraction},
          {"mean_decision_ms", c.mean_decision_ms},
          {"latency_samples", c.latency_samples},
          {"e2e_best_ms", c.e2e_best_ms},
          {"e2e_p50_ms", c.e2e_p50_ms},
          {"e2e_p99_ms", c.e2e_p99_ms},
          {"e2e_worst_ms", c.e2e_worst_ms},
          {"wall_s", c.wall_s}};
}

/// The recommendation: the cheapest candidate (smallest budget, then largest lead) within
/// `tolerance` of the best success rate with a miss rate at most `max_miss_rate`; if none keeps
/// the misses down, the cheapest within the tolerance. Returns its index and the reason.
std::pair<std::size_t, std::string> recommend(const std::vector<Candidate>& all,
                                              const TuneArgs& args) {
  double best = 0.0;
  std::size_t best_index = 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (all[i].success_rate() > best) {
      best = all[i].success_rate();
      best_index = i;
    }
  }
  std::vector<std::size_t> order(all.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (all[a].budget_ms != all[b].budget_ms) return all[a].budget_ms < all[b].budget_ms;
    return all[a].lead_ms > all[b].lead_ms;
  });
  std::ostringstream why;
  why << "best success rate " << best << " (budget " << all[best_index].budget_ms << " ms, lead "
      << all[best_index].lead_ms << " ms); tolerance " << args.tolerance << ", so at least "
      << best - args.tolerance << " qualifies; ";
  for (const bool misses_matter : {true, false}) {
    for (const std::size_t i : order) {
      const Candidate& c = all[i];
      if (c.success_rate() + 1e-12 < best - args.tolerance) continue;
      if (misses_matter && c.miss_rate() > args.max_miss_rate) continue;
      why << "the cheapest qualifying candidate is budget " << c.budget_ms << " ms with lead "
          << c.lead_ms << " ms: success " << c.success_rate() << ", planner misses " << c.misses
          << " of " << c.decisions << " decisions";
      if (!misses_matter)
        why << " (no candidate within the tolerance kept misses at or below " << args.max_miss_rate
            << " of decisions)";
      why << ", idle fraction " << c.idle_fraction << ", end-to-end latency p50 " << c.e2e_p50_ms
          << " ms, p99 " << c.e2e_p99_ms << " ms";
      return {i, why.str()};
    }
  }
  return {best_index, why.str() + "the best candidate"};  // not reached: the best qualifies
}

void write_csv(const std::string& path, const std::vector<Candidate>& all) {
  std::ofstream out(path);
  out << "budget_ms,lead_ms,tasks,successes,success_rate,mean_actions,dropped,timed_out,aborted,"
         "decisions,planner_misses,late_decisions,idle_fraction,mean_decision_ms,e2e_best_ms,"
         "e2e_p50_ms,e2e_p99_ms,e2e_worst_ms,wall_s\n";
  for (const Candidate& c : all) {
    out << c.budget_ms << "," << c.lead_ms << "," << c.tasks << "," << c.successes << ","
        << c.success_rate() << "," << c.mean_actions << "," << c.dropped << "," << c.timed_out
        << "," << c.aborted << "," << c.decisions << "," << c.misses << "," << c.late << ","
        << c.idle_fraction << "," << c.mean_decision_ms << "," << c.e2e_best_ms << ","
        << c.e2e_p50_ms << "," << c.e2e_p99_ms << "," << c.e2e_worst_ms << "," << c.wall_s << "\n";
  }
  if (!out) throw std::runtime_error("error writing CSV file '" + path + "'");
}

/// One panel of the tuning plot: a value per candidate, one line per lead over the budgets.
struct TuningPanel {
  std::string title;
  std::string y_label;
  std::function<double(double budget_ms, double lead_ms)> value;  ///< NaN: no such candidate
  bool from_zero = true;  ///< the axis starts at 0 (else it fits the values, with a margin)
  double min_top = 0.0;   ///< the axis reaches at least this high (its top: 1.15 x the largest)
  bool legend_low = false;
  std::optional<double> fixed_top;  ///< the axis ends here, whatever the values

  TuningPanel(std::string title_text, std::string y_text, std::function<double(double, double)> of,
              bool zero, double top = 0.0, bool low_legend = false,
              std::optional<double> fixed = std::nullopt)
      : title(std::move(title_text)),
        y_label(std::move(y_text)),
        value(std::move(of)),
        from_zero(zero),
        min_top(top),
        legend_low(low_legend),
        fixed_top(fixed) {}
};

/// Three panels side by side against the budget, one line per lead.
void write_tuning_png(const std::string& path, const TuneArgs& args,
                      const std::array<TuningPanel, 3>& panels) {
  const cv::Scalar colours[] = {
      {200, 80, 0}, {0, 0, 200}, {0, 150, 0}, {150, 0, 150}, {0, 140, 200}};
  std::vector<std::string> labels;
  for (const double b : args.budgets_ms) labels.push_back(number(b) + " ms");
  const int w = 540;
  const int h = 380;
  cv::Mat img(h, 3 * w, CV_8UC3, cv::Scalar(255, 255, 255));
  for (std::size_t p = 0; p < panels.size(); ++p) {
    std::vector<PlotSeries> series;
    double low = std::numeric_limits<double>::infinity();
    double high = -low;
    for (std::size_t l = 0; l < args.leads_ms.size(); ++l) {
      PlotSeries line{"lead " + number(args.leads_ms[l]) + " ms", colours[l % 5], {}, {}};
      for (const double b : args.budgets_ms) {
        const double v = panels[p].value(b, args.leads_ms[l]);
        if (std::isnan(v)) continue;
        line.values.push_back(v);
        low = std::min(low, v);
        high = std::max(high, v);
      }
      series.push_back(line);
    }
    double y_lo = 0.0;
    double y_hi =
        panels[p].fixed_top ? *panels[p].fixed_top : std::max(panels[p].min_top, high * 1.15);
    if (!panels[p].from_zero) {
      const double margin = std::max(0.02, (high - low) * 0.2);
      y_lo = low - margin;
      y_hi = high + margin;
    }
    draw_panel(img, {static_cast<int>(p) * w, 0, w, h}, panels[p].title, panels[p].y_label, labels,
               series, y_lo, y_hi, "", 0.0, panels[p].legend_low,
               "planner budget (executive.replan_budget_ms)");
  }
  if (!cv::imwrite(path, img)) throw std::runtime_error("cannot write PNG file '" + path + "'");
}

/// The candidate of (budget, lead) in `all`, or null.
template <class C>
const C* find_candidate(const std::vector<C>& all, double budget_ms, double lead_ms) {
  for (const C& c : all)
    if (c.budget_ms == budget_ms && c.lead_ms == lead_ms) return &c;
  return nullptr;
}

void write_png(const std::string& path, const std::vector<Candidate>& all, const TuneArgs& args) {
  auto of = [&all](double (*field)(const Candidate&)) {
    return [&all, field](double b, double l) {
      const Candidate* c = find_candidate(all, b, l);
      return c != nullptr ? field(*c) : std::numeric_limits<double>::quiet_NaN();
    };
  };
  write_tuning_png(
      path, args,
      {TuningPanel{"success rate over " + std::to_string(args.tasks) + " tasks", "success",
                   of([](const Candidate& c) { return c.success_rate(); }), true, 0.0, true, 1.0},
       TuningPanel{"arm idle between actions", "share of moving time",
                   of([](const Candidate& c) { return c.idle_fraction; }), true, 0.05 * 1.15},
       TuningPanel{"frame capture to first setpoint, p99", "ms",
                   of([](const Candidate& c) { return c.e2e_p99_ms; }), true, 1.15}});
}

void write_session_png(const std::string& path, const SessionTuning& t, const TuneArgs& args) {
  auto of = [&t](double (*field)(const SessionCandidate&)) {
    return [&t, field](double b, double l) {
      const SessionCandidate* c = find_candidate(t.candidates, b, l);
      return c != nullptr ? field(*c) : std::numeric_limits<double>::quiet_NaN();
    };
  };
  write_tuning_png(
      path, args,
      {TuningPanel{
           "decision quality (" + std::to_string(t.candidates.front().decisions) + " decisions)",
           "mean value of the chosen actions",
           of([](const SessionCandidate& c) { return c.quality; }), false},
       TuningPanel{"arm idle between actions (predicted)", "share of moving time",
                   of([](const SessionCandidate& c) { return c.idle_fraction(); }), true,
                   0.05 * 1.15},
       TuningPanel{"frame capture to first setpoint, p99 (predicted)", "ms",
                   of([](const SessionCandidate& c) { return c.e2e_p99_ms; }), true, 1.15}});
}

int run_tune_on_session(const TuneArgs& args) {
  SessionTuningOptions o;
  o.budgets_ms = args.budgets_ms;
  o.leads_ms = args.leads_ms;
  o.eval_rollouts = args.eval_rollouts;
  o.tolerance = args.tolerance;
  o.max_miss_rate = args.max_miss_rate;
  const auto start = std::chrono::steady_clock::now();
  o.progress = [&](int done, int total, int decisions) {
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::cerr << "tune-budget: candidate " << done << "/" << total << " (" << decisions
              << " decisions), " << std::fixed << std::setprecision(0) << elapsed
              << " s elapsed, ETA " << elapsed / done * (total - done) << " s" << std::defaultfloat
              << std::setprecision(6) << "\n";
  };
  std::filesystem::create_directories(args.out);
  const SessionTuning t = tune_on_session(args.session, o);
  nlohmann::json candidates = nlohmann::json::array();
  for (const SessionCandidate& c : t.candidates) candidates.push_back(to_json(c));
  const SessionCandidate& rec = t.candidates[t.recommended];
  const nlohmann::json report = {{"session", args.session},
                                 {"session_s", t.session_s},
                                 {"decisions", rec.decisions},
                                 {"ask_ahead_decisions", t.ask_ahead_decisions},
                                 {"actual_decisions", t.actual_decisions},
                                 {"eval_rollouts", args.eval_rollouts},
                                 {"tolerance", args.tolerance},
                                 {"max_miss_rate", args.max_miss_rate},
                                 {"recorded",
                                  {{"budget_ms", t.recorded_budget_ms},
                                   {"lead_ms", t.recorded_lead_ms},
                                   {"quality", t.recorded_quality},
                                   {"e2e_p50_ms", t.recorded_e2e_p50_ms},
                                   {"e2e_p99_ms", t.recorded_e2e_p99_ms},
                                   {"planner_misses", t.recorded_misses},
                                   {"idle_fraction", t.recorded_idle_fraction}}},
                                 {"candidates", candidates},
                                 {"recommended", to_json(rec)},
                                 {"why", t.why},
                                 {"wall_s", t.wall_s}};
  std::ofstream(args.out + "/tune_budget.json") << report.dump(2) << "\n";
  {
    std::ofstream csv(args.out + "/tune_budget.csv");
    csv << "budget_ms,lead_ms,decisions,quality,quality_se,changed,fallbacks,mean_rollouts,"
           "planner_misses,idle_fraction,e2e_best_ms,e2e_p50_ms,e2e_p99_ms,e2e_worst_ms\n";
    for (const SessionCandidate& c : t.candidates)
      csv << c.budget_ms << "," << c.lead_ms << "," << c.decisions << "," << c.quality << ","
          << c.quality_se << "," << c.changed << "," << c.fallbacks << "," << c.mean_rollouts << ","
          << c.misses << "," << c.idle_fraction() << "," << c.e2e_best_ms << "," << c.e2e_p50_ms
          << "," << c.e2e_p99_ms << "," << c.e2e_worst_ms << "\n";
    if (!csv) throw std::runtime_error("error writing CSV file '" + args.out + "/tune_budget.csv'");
  }
  write_session_png(args.out + "/tune_budget.png", t, args);
  for (const SessionCandidate& c : t.candidates)
    std::cout << "budget " << c.budget_ms << " ms, lead " << c.lead_ms << " ms: quality "
              << c.quality << " (+-" << c.quality_se << "), " << c.changed << "/" << c.decisions
              << " decisions changed, " << c.misses << " predicted misses, idle "
              << c.idle_fraction() << ", end-to-end p50 " << c.e2e_p50_ms << " ms p99 "
              << c.e2e_p99_ms << " ms" << (c.recorded ? "  (as recorded)" : "") << "\n";
  std::cout << "recorded: budget " << t.recorded_budget_ms << " ms, lead " << t.recorded_lead_ms
            << " ms: quality " << t.recorded_quality << ", end-to-end p50 " << t.recorded_e2e_p50_ms
            << " ms p99 " << t.recorded_e2e_p99_ms << " ms, " << t.recorded_misses
            << " misses, idle " << t.recorded_idle_fraction << "\n";
  std::cout << "tune-budget: recommended executive.replan_budget_ms " << rec.budget_ms
            << ", executive.lead_ms " << rec.lead_ms << "\n  why: " << t.why
            << "\ntune-budget: " << args.out << "/tune_budget.{csv,json,png} (" << std::fixed
            << std::setprecision(1) << t.wall_s << " s)" << std::defaultfloat
            << std::setprecision(6) << "\n";
  return 0;
}

int run_tune_budget(TuneArgs args) {
  if (args.session.empty() == (args.tasks == 0))
    throw std::invalid_argument("give either a SESSION directory or --tasks N (not both)");
  if (!args.session.empty()) {
    if (args.confirm_tasks > 0)
      throw std::invalid_argument(
          "--confirm-tasks: a live confirmation runs with --tasks N (the session form predicts "
          "from the recording; confirm its recommendation with --tasks N --budgets B --leads L "
          "--confirm-tasks M)");
    if (args.tolerance < 0.0) args.tolerance = 0.05;
    return run_tune_on_session(args);
  }
  if (args.tolerance < 0.0) args.tolerance = 0.1;
  std::filesystem::create_directories(args.out);
  const auto start = std::chrono::steady_clock::now();
  std::vector<Candidate> all;
  const int total = static_cast<int>(args.budgets_ms.size() * args.leads_ms.size());
  for (const double lead : args.leads_ms) {
    for (const double budget : args.budgets_ms) {
      all.push_back(measure(args, budget, lead, static_cast<int>(all.size()), total, start));
      const Candidate& c = all.back();
      std::cout << "budget " << budget << " ms, lead " << lead << " ms: " << c.successes << "/"
                << c.tasks << " solved, " << c.misses << " misses of " << c.decisions
                << " decisions, idle " << c.idle_fraction << ", end-to-end p50 " << c.e2e_p50_ms
                << " ms p99 " << c.e2e_p99_ms << " ms\n";
    }
  }
  const auto [chosen, why] = recommend(all, args);
  nlohmann::json candidates = nlohmann::json::array();
  for (const Candidate& c : all) candidates.push_back(to_json(c));
  const nlohmann::json report = {{"tasks", args.tasks},
                                 {"seed", args.seed},
                                 {"observation", args.observation},
                                 {"tolerance", args.tolerance},
                                 {"max_miss_rate", args.max_miss_rate},
                                 {"candidates", candidates},
                                 {"recommended", to_json(all[chosen])},
                                 {"why", why}};
  std::ofstream(args.out + "/tune_budget.json") << report.dump(2) << "\n";
  write_csv(args.out + "/tune_budget.csv", all);
  write_png(args.out + "/tune_budget.png", all, args);
  std::cout << "tune-budget: recommended executive.replan_budget_ms " << all[chosen].budget_ms
            << ", executive.lead_ms " << all[chosen].lead_ms << "\n  why: " << why << "\n";
  int exit_code = 0;
  nlohmann::json full = report;
  if (args.confirm_tasks > 0) {
    const Candidate& predicted = all[chosen];
    TuneArgs live = args;
    live.tasks = args.confirm_tasks;
    live.seed = args.confirm_seed >= 0 ? args.confirm_seed : args.seed + 1000;
    live.out = args.out + "/confirm";
    const Candidate c = measure(live, predicted.budget_ms, predicted.lead_ms, 0, 1, start);
    const bool quality_held = c.success_rate() + 1e-12 >= predicted.success_rate() - args.tolerance;
    const double latency_error = predicted.e2e_p50_ms > 0.0
                                     ? (c.e2e_p50_ms - predicted.e2e_p50_ms) / predicted.e2e_p50_ms
                                     : 0.0;
    const bool latency_held =
        predicted.e2e_p50_ms > 0.0 && std::abs(latency_error) <= args.latency_tolerance;
    full["confirmation"] = {{"seed", live.seed},
                            {"run", to_json(c)},
                            {"quality_held", quality_held},
                            {"success_rate_predicted", predicted.success_rate()},
                            {"success_rate_live", c.success_rate()},
                            {"latency_held", latency_held},
                            {"e2e_p50_predicted_ms", predicted.e2e_p50_ms},
                            {"e2e_p50_live_ms", c.e2e_p50_ms},
                            {"e2e_p50_error", latency_error},
                            {"e2e_p99_predicted_ms", predicted.e2e_p99_ms},
                            {"e2e_p99_live_ms", c.e2e_p99_ms},
                            {"latency_tolerance", args.latency_tolerance},
                            {"held", quality_held && latency_held}};
    std::cout << "tune-budget: confirmed live on " << c.tasks << " new tasks (seed " << live.seed
              << "): success " << c.success_rate() << " against " << predicted.success_rate()
              << " tuned (" << (quality_held ? "within" : "NOT within") << " the tolerance "
              << args.tolerance << "); end-to-end p50 " << c.e2e_p50_ms << " ms against "
              << predicted.e2e_p50_ms << " ms predicted (" << std::showpos << latency_error * 100.0
              << std::noshowpos << "%, " << (latency_held ? "within" : "NOT within") << " "
              << args.latency_tolerance * 100.0 << "%); p99 " << c.e2e_p99_ms << " ms against "
              << predicted.e2e_p99_ms << " ms\n";
    if (!(quality_held && latency_held)) exit_code = 3;
    std::ofstream(args.out + "/tune_budget.json") << full.dump(2) << "\n";
  }
  std::cout << "tune-budget: " << args.out << "/tune_budget.{csv,json,png}\n";
  return exit_code;
}

void setup_tune_budget(CLI::App& sub) {
  auto args = std::make_shared<TuneArgs>();
  sub.add_option("session", args->session,
                 "a recorded session to tune on (instead of --tasks N live tasks)");
  sub.add_option("--tasks", args->tasks, "tasks per candidate (the same tasks for each)")
      ->check(CLI::Range(1, 200));
  sub.add_option("--eval-rollouts", args->eval_rollouts,
                 "SESSION: roll-outs scoring each chosen action")
      ->check(CLI::Range(1, 4096));
  sub.add_option("--budgets", args->budgets_ms, "planner budgets to try (ms)")
      ->delimiter(',')
      ->check(CLI::Range(1.0, 60000.0));
  sub.add_option("--leads", args->leads_ms, "ask-ahead leads to try (ms)")
      ->delimiter(',')
      ->check(CLI::Range(0.0, 10000.0));
  sub.add_option("--tolerance", args->tolerance,
                 "quality below the best that still qualifies: success rate with --tasks "
                 "(default 0.1), decision value with SESSION (default 0.05)")
      ->check(CLI::Range(0.0, 2.0));
  sub.add_option("--max-miss-rate", args->max_miss_rate,
                 "planner misses per decision a qualifying candidate may have")
      ->check(CLI::Range(0.0, 1.0));
  sub.add_option("--seed", args->seed, "task seed")->check(CLI::Range(0, 1 << 30));
  sub.add_option("--observation", args->observation, "camera or ground-truth")
      ->check(CLI::IsMember({"camera", "ground-truth"}));
  sub.add_option("--confirm-tasks", args->confirm_tasks,
                 "then run the recommendation live on this many new tasks and check it held")
      ->check(CLI::Range(0, 200));
  sub.add_option("--confirm-seed", args->confirm_seed,
                 "seed of the confirmation's tasks (default: --seed + 1000)")
      ->check(CLI::Range(0, 1 << 30));
  sub.add_option("--latency-tolerance", args->latency_tolerance,
                 "the confirmation's end-to-end p50 may differ from the tuned one by this share")
      ->check(CLI::Range(0.0, 10.0));
  sub.add_option("--cell", args->cell, "cell file (default: the shipped config/cell.yaml)");
  sub.add_option("--out", args->out, "output directory");
  sub.callback([args]() {
    try {
      set_exit_code(run_tune_budget(*args));
    } catch (const std::invalid_argument& e) {  // a bad option (ReplayOptionError too)
      std::cerr << "tune-budget: " << e.what() << "\n";
      set_exit_code(2);
    } catch (const std::exception& e) {
      std::cerr << "tune-budget: " << e.what() << "\n";
      set_exit_code(1);
    }
  });
}

const bool kRegistered = register_command(
    {"tune-budget",
     "Tune rhpd's planner budget and ask-ahead lead on a recorded session (SESSION) or on the "
     "whole runtime (--tasks N: rhpd against the virtual cell): quality, misses, idle fraction "
     "and end-to-end latency per candidate",
     &setup_tune_budget});

}  // namespace
}  // namespace rhp::app
