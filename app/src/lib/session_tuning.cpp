#include "rhp/app/session_tuning.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include "rhp/app/evaluation.h"
#include "rhp/app/session_replay.h"
#include "rhp/recording/session_reader.h"
#include "rhp/rt/executive.h"

namespace rhp::app {
namespace {

using recording::SessionError;

/// One executed action of the session: its decision and the stamps of its stage record.
struct ExecutedAction {
  RecordedDecision decision;
  bool ask_ahead = false;      ///< asked while the previous action ran
  bool first_of_task = false;  ///< no idle time before it counts
  std::int64_t requested_ns = 0;
  std::int64_t queue_ns = 0;
  std::int64_t search_ns = 0;
  std::int64_t published_ns = 0;
  std::int64_t first_setpoint_ns = 0;
  std::int64_t action_end_ns = 0;
  std::int64_t previous_end_ns = 0;  ///< the previous executed action's end (0: none)
  std::int64_t e2e_ns = 0;           ///< recorded capture (or observation) to first setpoint
  std::int64_t handoff_ns = 0;       ///< from "decision out and arm free" to first setpoint
  double rollouts_per_ms = 0.0;      ///< the recorded search's rate
};

std::int64_t stamp_of(const nlohmann::json& stamps, const char* name, const std::string& where) {
  const auto it = stamps.find(name);
  if (it == stamps.end() || !it->is_number_integer())
    throw SessionError(where + ": stage record without stamps." + name);
  return it->get<std::int64_t>();
}

std::vector<ExecutedAction> read_executed_actions(const std::string& dir,
                                                  const recording::Manifest& manifest,
                                                  double& session_s) {
  const auto decision_file = manifest.stream_files.find(recording::Stream::kDecision);
  if (decision_file == manifest.stream_files.end())
    throw SessionError(dir + "/manifest.json: the session has no decision stream");
  const std::string path = dir + "/" + decision_file->second;
  std::map<std::uint64_t, RecordedDecision> decisions;
  std::vector<ExecutedAction> actions;
  std::int64_t first_stamp = 0;
  std::int64_t last_stamp = 0;
  (void)recording::for_each_record(path, [&](const recording::Record& r) {
    if (first_stamp == 0) first_stamp = r.stamp_ns;
    last_stamp = r.stamp_ns;
    if (r.type == recording::kDecisionType) {
      RecordedDecision d = parse_decision_record(r.payload, path, r.offset, r.stamp_ns);
      decisions[d.request_id] = std::move(d);
      return;
    }
    if (r.type != recording::kStageTimingType) return;
    const std::string where = path + ": offset " + std::to_string(r.offset);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(r.payload);
    } catch (const nlohmann::json::exception& e) {
      throw SessionError(where + ": stage record is not JSON: " + e.what());
    }
    const std::uint64_t id = j.value("request_id", std::uint64_t{0});
    const auto d = decisions.find(id);
    if (d == decisions.end())
      throw SessionError(where + ": stage record of request " + std::to_string(id) +
                         " without its decision record before it");
    const nlohmann::json& stamps = j.contains("stamps") ? j["stamps"] : nlohmann::json::object();
    if (!stamps.contains("action_end_ns"))
      throw SessionError(where +
                         ": the session was recorded without the actions' planned ends "
                         "(stamps.action_end_ns); tune its cell with --tasks N instead");
    ExecutedAction a;
    a.decision = d->second;
    a.requested_ns = stamp_of(stamps, "requested_ns", where);
    a.published_ns = stamp_of(stamps, "published_ns", where);
    a.first_setpoint_ns = stamp_of(stamps, "first_setpoint_ns", where);
    a.action_end_ns = stamp_of(stamps, "action_end_ns", where);
    const std::int64_t from = stamps.contains("capture_ns")
                                  ? stamp_of(stamps, "capture_ns", where)
                                  : stamp_of(stamps, "observed_ns", where);
    a.e2e_ns = a.first_setpoint_ns - from;
    const nlohmann::json& durations =
        j.contains("durations_ns") ? j["durations_ns"] : nlohmann::json::object();
    a.queue_ns = durations.value("queue", std::int64_t{0});
    a.search_ns = durations.value("search", std::int64_t{0});
    actions.push_back(std::move(a));
  });
  if (actions.empty())
    throw SessionError(path + ": the session executed no decided action: nothing to tune on");
  session_s = static_cast<double>(last_stamp - first_stamp) / 1e9;

  // Task starts, from the events: the idle time before a task's first action is not idle.
  std::vector<std::int64_t> task_starts;
  const auto events_file = manifest.stream_files.find(recording::Stream::kEvents);
  if (events_file != manifest.stream_files.end()) {
    (void)recording::for_each_record(
        dir + "/" + events_file->second, [&](const recording::Record& r) {
          if (r.type != recording::kEventType) return;
          const nlohmann::json j = nlohmann::json::parse(r.payload, nullptr, false);
          if (j.is_object() && j.value("kind", std::string()) == "task_start")
            task_starts.push_back(r.stamp_ns);
        });
  }
  for (std::size_t k = 0; k < actions.size(); ++k) {
    ExecutedAction& a = actions[k];
    if (k > 0) a.previous_end_ns = actions[k - 1].action_end_ns;
    a.ask_ahead = k > 0 && a.requested_ns < a.previous_end_ns;
    const bool task_started_between =
        std::any_of(task_starts.begin(), task_starts.end(), [&](std::int64_t t) {
          return t > (k > 0 ? actions[k - 1].first_setpoint_ns : 0) && t <= a.requested_ns;
        });
    a.first_of_task = k == 0 || (!a.ask_ahead && task_started_between);
    const std::int64_t free_ns =
        a.ask_ahead ? std::max(a.published_ns, a.previous_end_ns) : a.published_ns;
    a.handoff_ns = std::max<std::int64_t>(0, a.first_setpoint_ns - free_ns);
  }
  // Rates: the decision's own when its search ran long enough to measure, else the median.
  std::vector<double> rates;
  for (ExecutedAction& a : actions) {
    const double ms = static_cast<double>(a.search_ns) / 1e6;
    if (ms >= 1.0 && a.decision.rollouts > 0) {
      a.rollouts_per_ms = a.decision.rollouts / ms;
      rates.push_back(a.rollouts_per_ms);
    }
  }
  if (rates.empty())
    throw SessionError(path + ": no recorded search completed a roll-out: no rate to scale by");
  const double median_rate = percentile(rates, 50.0);
  for (ExecutedAction& a : actions)
    if (a.rollouts_per_ms <= 0.0) a.rollouts_per_ms = median_rate;
  return actions;
}

/// The candidate's search for action `a`: its window and roll-outs (full waves at the rate).
struct CandidateSearch {
  std::int64_t search_ns = 0;
  int rollouts = 0;
};

CandidateSearch search_for(const ExecutedAction& a, bool ask_ahead, std::int64_t budget_ns,
                           std::int64_t lead_ns, const DecisionReplayer::RecordedTiming& timing) {
  // An ask-ahead decision's window by the executive's own rule, with the candidate's lead and
  // the recorded ask-ahead and minimum budgets.
  rt::ExecutiveConfig rule;
  rule.lead_ns = lead_ns;
  rule.ask_ahead_budget_ns = timing.ask_ahead_budget_ns;
  rule.min_budget_ns = timing.min_budget_ns;
  const std::int64_t window =
      ask_ahead
          ? rt::ask_ahead_deadline_ns(rule, a.previous_end_ns, a.requested_ns) - a.requested_ns
          : budget_ns;
  const std::int64_t search_window = std::max<std::int64_t>(0, window - a.queue_ns);
  const double possible = static_cast<double>(search_window) / 1e6 * a.rollouts_per_ms;
  const int waves = static_cast<int>(std::floor(possible / timing.lanes + 1e-9));
  CandidateSearch s;
  s.rollouts = std::min(waves * timing.lanes, timing.max_rollouts);
  // The search publishes when its last full wave ends (the planner does not start a wave it
  // cannot finish); a fallback takes no roll-out time.
  s.search_ns = static_cast<std::int64_t>(s.rollouts / a.rollouts_per_ms * 1e6);
  return s;
}

bool same_action(const sim::Action& x, const sim::Action& y) {
  return x.dx == y.dx && x.dy == y.dy && x.dyaw == y.dyaw && x.jaw == y.jaw;
}

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

nlohmann::json to_json(const SessionCandidate& c) {
  return {{"budget_ms", c.budget_ms},
          {"lead_ms", c.lead_ms},
          {"recorded", c.recorded},
          {"decisions", c.decisions},
          {"quality", c.quality},
          {"quality_se", c.quality_se},
          {"changed", c.changed},
          {"fallbacks", c.fallbacks},
          {"mean_rollouts", c.mean_rollouts},
          {"planner_misses", c.misses},
          {"miss_rate", c.miss_rate()},
          {"idle_s", c.idle_s},
          {"moving_s", c.moving_s},
          {"idle_fraction", c.idle_fraction()},
          {"e2e_best_ms", c.e2e_best_ms},
          {"e2e_p50_ms", c.e2e_p50_ms},
          {"e2e_p99_ms", c.e2e_p99_ms},
          {"e2e_worst_ms", c.e2e_worst_ms}};
}

SessionTuning tune_on_session(const std::string& dir, const SessionTuningOptions& options) {
  if (options.budgets_ms.empty() || options.leads_ms.empty())
    throw ReplayOptionError("--budgets and --leads: at least one value each");
  for (const double b : options.budgets_ms)
    if (!(b > 0.0)) throw ReplayOptionError("--budgets " + number(b) + ": must be > 0 ms");
  for (const double l : options.leads_ms)
    if (!(l >= 0.0)) throw ReplayOptionError("--leads " + number(l) + ": must be >= 0 ms");
  const auto wall_start = std::chrono::steady_clock::now();
  const recording::Manifest manifest = recording::read_manifest(dir);
  DecisionReplayer replayer(dir, manifest, ReplaySearchChange{});
  const DecisionReplayer::RecordedTiming& timing = replayer.recorded_timing();
  if (options.eval_rollouts < 1 || options.eval_rollouts > timing.max_rollouts)
    throw ReplayOptionError("--eval-rollouts " + std::to_string(options.eval_rollouts) +
                            ": must be in [1, " + std::to_string(timing.max_rollouts) + "]");

  SessionTuning out;
  const std::vector<ExecutedAction> actions = read_executed_actions(dir, manifest, out.session_s);
  for (const ExecutedAction& a : actions)
    (a.ask_ahead ? out.ask_ahead_decisions : out.actual_decisions)++;
  out.recorded_budget_ms = static_cast<double>(timing.replan_budget_ns) / 1e6;
  out.recorded_lead_ms = static_cast<double>(timing.lead_ns) / 1e6;

  // Evaluations are shared: one per decision and distinct chosen action, with the decision's
  // evaluation seed (a paired comparison of the candidates).
  std::vector<std::vector<std::pair<sim::Action, ActionValue>>> evaluated(actions.size());
  auto value_of = [&](std::size_t k, const sim::Action& action) {
    for (const auto& [seen, v] : evaluated[k])
      if (same_action(seen, action)) return v;
    const std::uint64_t seed = actions[k].decision.seed ^ 0x5eed'7a1e'0f'b00dULL;
    const ActionValue v =
        replayer.evaluate_action(actions[k].decision, action, options.eval_rollouts, seed);
    evaluated[k].emplace_back(action, v);
    return v;
  };
  std::vector<std::map<int, sim::Action>> chosen(actions.size());  // by roll-out count
  auto choice_of = [&](std::size_t k, int rollouts) {
    const auto it = chosen[k].find(rollouts);
    if (it != chosen[k].end()) return it->second;
    const DecisionVerdict v = replayer.replay_count(actions[k].decision, rollouts);
    chosen[k].emplace(rollouts, v.replayed_action);
    return v.replayed_action;
  };

  // The recorded actions, scored as the candidates' will be; the recorded timeline's figures.
  {
    std::vector<double> e2e;
    double quality = 0.0;
    double idle = 0.0;
    double moving = 0.0;
    for (std::size_t k = 0; k < actions.size(); ++k) {
      const ExecutedAction& a = actions[k];
      quality += value_of(k, a.decision.action).mean;
      e2e.push_back(static_cast<double>(a.e2e_ns) / 1e6);
      if (a.ask_ahead && a.published_ns > a.previous_end_ns) ++out.recorded_misses;
      if (!a.first_of_task)
        idle += static_cast<double>(
                    std::max<std::int64_t>(0, a.first_setpoint_ns - a.previous_end_ns)) /
                1e9;
      moving += static_cast<double>(a.action_end_ns - a.first_setpoint_ns) / 1e9;
    }
    out.recorded_quality = quality / static_cast<double>(actions.size());
    out.recorded_e2e_p50_ms = percentile(e2e, 50.0);
    out.recorded_e2e_p99_ms = percentile(e2e, 99.0);
    out.recorded_idle_fraction = moving > 0.0 ? idle / moving : 0.0;
  }

  const int total = static_cast<int>(options.budgets_ms.size() * options.leads_ms.size());
  for (const double lead_ms : options.leads_ms) {
    for (const double budget_ms : options.budgets_ms) {
      SessionCandidate c;
      c.budget_ms = budget_ms;
      c.lead_ms = lead_ms;
      c.recorded = std::abs(budget_ms - out.recorded_budget_ms) < 1e-9 &&
                   std::abs(lead_ms - out.recorded_lead_ms) < 1e-9;
      const auto budget_ns = static_cast<std::int64_t>(budget_ms * 1e6);
      const auto lead_ns = static_cast<std::int64_t>(lead_ms * 1e6);
      std::vector<double> e2e;
      std::vector<double> values;
      double variance_sum = 0.0;
      double rollouts_sum = 0.0;
      std::int64_t delay = 0;  // how much later than recorded the previous action started
      for (std::size_t k = 0; k < actions.size(); ++k) {
        const ExecutedAction& a = actions[k];
        CandidateSearch s = search_for(a, a.ask_ahead, budget_ns, lead_ns, timing);
        std::int64_t start = 0;
        const std::int64_t published = a.published_ns + delay + (s.search_ns - a.search_ns);
        if (a.ask_ahead) {
          const std::int64_t boundary = a.previous_end_ns + delay;
          if (published > boundary) {
            // A miss: the executive drops the late decision and plans from the actual scene at
            // the boundary with the budget (rt/executive.cpp); that search stands in for it.
            ++c.misses;
            s = search_for(a, false, budget_ns, lead_ns, timing);
            start = boundary + a.queue_ns + s.search_ns + a.handoff_ns;
          } else {
            start = boundary + a.handoff_ns;
          }
        } else {
          start = published + a.handoff_ns;
        }
        const sim::Action action = choice_of(k, s.rollouts);
        const ActionValue v = value_of(k, action);
        values.push_back(v.mean);
        variance_sum += v.standard_error * v.standard_error;
        rollouts_sum += s.rollouts;
        if (s.rollouts == 0) ++c.fallbacks;
        if (!same_action(action, a.decision.action)) ++c.changed;
        const std::int64_t new_delay = start - a.first_setpoint_ns;
        e2e.push_back(static_cast<double>(a.e2e_ns + new_delay - delay) / 1e6);
        if (!a.first_of_task)
          c.idle_s +=
              static_cast<double>(std::max<std::int64_t>(0, start - (a.previous_end_ns + delay))) /
              1e9;
        c.moving_s += static_cast<double>(a.action_end_ns - a.first_setpoint_ns) / 1e9;
        delay = new_delay;
      }
      c.decisions = static_cast<int>(actions.size());
      double sum = 0.0;
      for (const double v : values) sum += v;
      c.quality = sum / c.decisions;
      c.quality_se = std::sqrt(variance_sum) / c.decisions;
      c.mean_rollouts = rollouts_sum / c.decisions;
      c.e2e_best_ms = *std::min_element(e2e.begin(), e2e.end());
      c.e2e_worst_ms = *std::max_element(e2e.begin(), e2e.end());
      c.e2e_p50_ms = percentile(e2e, 50.0);
      c.e2e_p99_ms = percentile(e2e, 99.0);
      out.candidates.push_back(c);
      if (options.progress)
        options.progress(static_cast<int>(out.candidates.size()), total, c.decisions);
    }
  }

  // The recommendation: the cheapest qualifying candidate.
  std::size_t best = 0;
  for (std::size_t i = 1; i < out.candidates.size(); ++i)
    if (out.candidates[i].quality > out.candidates[best].quality) best = i;
  const double best_quality = out.candidates[best].quality;
  std::vector<std::size_t> order(out.candidates.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) {
    const SessionCandidate& a = out.candidates[x];
    const SessionCandidate& b = out.candidates[y];
    if (a.budget_ms != b.budget_ms) return a.budget_ms < b.budget_ms;
    return a.lead_ms > b.lead_ms;
  });
  std::ostringstream why;
  why << "best decision quality " << best_quality << " (budget " << out.candidates[best].budget_ms
      << " ms, lead " << out.candidates[best].lead_ms
      << " ms; the mean value of the chosen actions over " << actions.size()
      << " decisions, each scored by " << options.eval_rollouts << " roll-outs); tolerance "
      << options.tolerance << ", so at least " << best_quality - options.tolerance
      << " qualifies; ";
  for (const bool misses_matter : {true, false}) {
    for (const std::size_t i : order) {
      const SessionCandidate& c = out.candidates[i];
      if (c.quality + 1e-12 < best_quality - options.tolerance) continue;
      if (misses_matter && c.miss_rate() > options.max_miss_rate) continue;
      why << "the cheapest qualifying candidate is budget " << c.budget_ms << " ms with lead "
          << c.lead_ms << " ms: quality " << c.quality << " (+-" << c.quality_se << "), "
          << c.changed << " of " << c.decisions << " decisions changed, predicted misses "
          << c.misses;
      if (!misses_matter)
        why << " (no candidate within the tolerance kept predicted misses at or below "
            << options.max_miss_rate << " of decisions)";
      why << ", idle fraction " << c.idle_fraction() << ", end-to-end latency p50 " << c.e2e_p50_ms
          << " ms, p99 " << c.e2e_p99_ms << " ms";
      out.recommended = i;
      out.why = why.str();
      out.wall_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
      return out;
    }
  }
  out.recommended = best;  // not reached: the best qualifies
  out.why = why.str() + "the best candidate";
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return out;
}

}  // namespace rhp::app
