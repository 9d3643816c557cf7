#pragma once
// `rhp tune-budget SESSION`: the latency budgets tuned on a recorded session, without the arm.
//
// For each candidate planner budget (executive.replan_budget_ms) and ask-ahead lead
// (executive.lead_ms), every executed decision of the session is planned again with the work
// that candidate would have left it, and the session's timeline is moved accordingly:
//
//  - Search window. A decision from the actual scene (the arm waits for it) gets the budget; an
//    ask-ahead decision (asked while the previous action ran) is due `lead` before that action's
//    recorded end, but never sooner than executive.min_budget_ms after asking (rt/executive.h).
//    Its search is the window less the recorded queueing.
//  - Work. The search's roll-outs are the window's full waves at the decision's recorded rate
//    (roll-outs completed per ms of its recorded search): the work the recording machine would
//    have done, as a count-limited search, so a tuning run is reproducible and does not depend on
//    the load of the machine it runs on (DecisionReplayer::replay_count).
//  - Quality. Each chosen action is scored by `eval_rollouts` roll-outs that start with it
//    (DecisionReplayer::evaluate_action: mean discounted return, success = +1, drop = -1), seeded
//    per decision so that every candidate's action at a decision sees the same random numbers.
//    A search's own best score is biased upwards by its selection and more so the more it ran;
//    this one is not. The candidate's quality is the mean over the decisions.
//  - Timeline. The action durations are the recorded ones; the decision of action k is
//    published its search-time difference later (plus the delay the earlier actions built up),
//    the action starts when both the decision is out and, for an ask-ahead one, the previous
//    action has ended, plus the recorded hand-off to the first setpoint. An ask-ahead decision
//    published after the previous action's end is a planner miss; the arm's idle time is the
//    gap between an action's end and the next one's start within a task. End-to-end latency
//    (frame capture, or the observation, to first setpoint) moves with the action's start.
//
// The recommendation is the cheapest candidate (smallest budget, then largest lead) whose
// quality is within `tolerance` of the best and whose predicted misses stay at most
// `max_miss_rate` of the decisions; the reason is given in words.
//
// Needs a session recorded with each action's planned end (stage records' action_end_ns);
// older sessions are refused with that reason (their budgets tune with `--tasks N`).

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace rhp::app {

struct SessionTuningOptions {
  std::vector<double> budgets_ms = {60, 150, 300};
  std::vector<double> leads_ms = {50, 100, 200};
  int eval_rollouts = 32;       ///< roll-outs scoring each chosen action
  double tolerance = 0.05;      ///< quality (value units) below the best that still qualifies
  double max_miss_rate = 0.05;  ///< predicted misses per decision a qualifying candidate may have
  /// Called after each candidate's decisions: (candidates done, candidates, decisions per one).
  std::function<void(int, int, int)> progress;
};

struct SessionCandidate {
  double budget_ms = 0.0;
  double lead_ms = 0.0;
  bool recorded = false;    ///< the session's own budget and lead
  int decisions = 0;        ///< executed decisions planned again
  double quality = 0.0;     ///< mean evaluated value of the chosen actions
  double quality_se = 0.0;  ///< standard error of that mean (over the decisions' estimates)
  int changed = 0;          ///< decisions whose chosen action differs from the recorded one
  int fallbacks = 0;        ///< windows too short for one wave: the policy's sample
  double mean_rollouts = 0.0;
  int misses = 0;  ///< ask-ahead decisions predicted to arrive after their action's end
  double idle_s = 0.0;
  double moving_s = 0.0;
  double e2e_best_ms = 0.0;
  double e2e_p50_ms = 0.0;
  double e2e_p99_ms = 0.0;
  double e2e_worst_ms = 0.0;
  [[nodiscard]] double miss_rate() const {
    return decisions > 0 ? static_cast<double>(misses) / decisions : 0.0;
  }
  [[nodiscard]] double idle_fraction() const { return moving_s > 0.0 ? idle_s / moving_s : 0.0; }
};

struct SessionTuning {
  std::vector<SessionCandidate> candidates;  ///< budgets x leads, leads outer
  std::size_t recommended = 0;
  std::string why;
  // The session as recorded, through the same formulas (a check of the timeline model: at the
  // recorded budget and lead it predicts the recorded latencies).
  double recorded_budget_ms = 0.0;
  double recorded_lead_ms = 0.0;
  double recorded_quality = 0.0;  ///< the recorded actions, scored as the candidates' are
  double recorded_e2e_p50_ms = 0.0;
  double recorded_e2e_p99_ms = 0.0;
  int recorded_misses = 0;  ///< ask-ahead decisions published after their action's end
  double recorded_idle_fraction = 0.0;
  int ask_ahead_decisions = 0;
  int actual_decisions = 0;
  double session_s = 0.0;
  double wall_s = 0.0;
};

/// Tunes on `session_dir`. Throws recording::SessionError for a session it cannot use (naming the
/// file, and the offset where a record is at fault; a session without decisions or without the
/// actions' planned ends says so) and ReplayOptionError for bad options.
[[nodiscard]] SessionTuning tune_on_session(const std::string& session_dir,
                                            const SessionTuningOptions& options);

[[nodiscard]] nlohmann::json to_json(const SessionCandidate& c);

}  // namespace rhp::app
