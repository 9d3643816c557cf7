#pragma once
// Receding horizon planning (README): from a root state, stochastic roll-outs of H actions
// sampled from the heuristic's policy, each scored
//
//     R = sum_{t=1..T} gamma^(t-1) r_t  +  [T == H and not terminal] gamma^H v(s_H)
//
// where a roll-out that ends early (success, drop, timeout) is scored by its rewards alone, with
// no bootstrap. The search returns the first action of the best roll-out (ties: lowest index).
//
// How it runs:
//  - Roll-outs run in *lanes*: N lanes (N = PlannerOptions::rollouts), each with its own World,
//    built once per task and restored from the root snapshot for every roll-out. Lane l runs
//    roll-outs l, l + N, l + 2N, ... (one *wave* = N roll-outs in lockstep). Worker w of the
//    pool owns lanes l with l % threads == w for the planner's life, so each worker owns its
//    Worlds and its heuristic clone (mjpc-style per-worker scratch).
//  - Lockstep batching: at step t, every active lane's state goes to the heuristic together —
//    per worker (kPerWorker: each worker queries its own lanes, no synchronisation inside a
//    wave) or gathered across workers (kGathered: one call for all lanes, a barrier per step),
//    or one query per lane (kUnbatched, for comparison).
//  - Anytime: the search runs waves until the TerminationCondition says stop (checked before
//    every action of every lane), and calls `on_wave` with the best-so-far after each wave.
//    An aborted wave keeps the roll-outs that had already ended. A roll-out cut short by the
//    stop after d >= 1 actions whose state s_d had been evaluated is kept as *truncated*, scored
//    sum_{t<=d} gamma^(t-1) r_t + gamma^d v(s_d) (a shorter horizon, no extra heuristic call);
//    without that, a deadline shorter than one wave would keep only roll-outs that ended early —
//    mostly drops — and bias the choice towards them. Truncated roll-outs compete for the best
//    but are not counted in rollouts_completed.
//  - Determinism: roll-out i draws from Rng::derive(seed, i) and always runs in lane i % N, whose
//    World has the same history whatever the thread count. So the result is a function of the
//    seed, the root and the *set* of completed roll-outs; a count-limited search (no deadline)
//    is bit-identical for any number of threads and any batch mode.
//  - Before any roll-out completes there is no best roll-out; the result then carries the
//    policy's sample at the root (what roll-out 0 would have started with), `fallback` = true.
//
// Threads: a Planner is used by one thread at a time (the caller works as worker 0; the pool's
// other threads live as long as the Planner). `search` blocks its caller until it stops.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rhp/sim/agent.h"
#include "rhp/sim/config.h"
#include "rhp/sim/episode.h"
#include "rhp/sim/heuristic.h"
#include "rhp/sim/real_to_sim.h"
#include "rhp/sim/termination.h"
#include "rhp/sim/world.h"

namespace rhp::sim {

enum class BatchMode {
  kUnbatched,  ///< one heuristic query per roll-out per step (the baseline batching is judged by)
  kPerWorker,  ///< each worker queries all of its active lanes at step t in one call
  kGathered,   ///< one query per step for all lanes of all workers (barrier per step)
};
const char* to_string(BatchMode mode);
/// "unbatched", "per-worker" or "gathered"; throws std::invalid_argument otherwise.
BatchMode parse_batch_mode(const std::string& text);

struct PlannerOptions {
  int rollouts = 8;  ///< N: lanes, i.e. roll-outs per wave (and per count-limited search)
  int horizon = 4;   ///< H: actions per roll-out
  int threads = 1;   ///< workers, including the calling thread; clamped to [1, rollouts]
  BatchMode batch = BatchMode::kPerWorker;
  /// Storage cap: a search never completes more roll-outs than this, whatever the condition.
  int max_rollouts = 4096;
  /// With a deadline, do not start a wave that the last wave's duration says cannot finish in
  /// time (it would be aborted and its work thrown away); the search returns early instead.
  bool skip_unfinishable_waves = true;
  /// Keep each roll-out's predicted scene states (for display); off saves copying.
  bool keep_predicted_states = true;
  /// Robustness to the model's error: the planner's World is the observed scene with nominal
  /// masses and frictions, so an object its model stops just short of an edge may fall in the
  /// executed world. A predicted state (running, or a success: a target pushed into a region by
  /// an edge may overshoot in the world) in which an object's centre lies within
  /// edge_risk_margin_m of a table edge costs edge_risk_cost x (1 - distance / margin), taken
  /// from that step's reward (so from the roll-out's score); a predicted drop costs its reward
  /// only. 0: off, the paper's plain returns.
  double edge_risk_margin_m = 0.0;
  double edge_risk_cost = 0.5;
};

/// The edge-risk cost of `state` under `options` (0 with the margin off): the largest over its
/// objects of edge_risk_cost x (1 - distance of the centre to the nearest edge / margin), clamped
/// to [0, edge_risk_cost].
[[nodiscard]] double edge_risk_cost(const SceneState& state, const PlannerOptions& options);

/// One completed roll-out.
struct RolloutRecord {
  int index = -1;  ///< roll-out index: its Rng stream and lane (index % rollouts)
  double score = 0.0;
  double bootstrap_value = 0.0;  ///< v(s_H) used, 0 if the roll-out ended early
  bool bootstrapped = false;
  bool truncated = false;  ///< cut short by the stop, bootstrapped at its last evaluated state
  Outcome outcome = Outcome::kRunning;  ///< kRunning: reached the horizon (or truncated)
  std::vector<Action> actions;          ///< executed (clipped) actions; actions[0] is the first
  std::vector<double> rewards;          ///< r_1 .. r_T
  std::vector<SceneState> predicted;    ///< s_1 .. s_T (if keep_predicted_states)
};

struct SearchResult {
  Action action;               ///< first action of the best roll-out (or the fallback sample)
  double score = 0.0;          ///< best roll-out's score (fallback: the root's value estimate)
  int best_index = -1;         ///< best roll-out's index, -1 with no completed roll-out
  bool fallback = true;        ///< no roll-out completed or truncated: `action` is the root sample
  int rollouts_completed = 0;  ///< reached the horizon or ended (truncated ones not counted)
  int rollouts_truncated = 0;
  int rollouts_started = 0;
  int waves = 0;  ///< waves started
  StopReason stop = StopReason::kNone;
  double elapsed_ms = 0.0;    ///< wall time of the search
  double physics_ms = 0.0;    ///< World::execute/restore time, summed over workers
  double heuristic_ms = 0.0;  ///< Heuristic::evaluate time, summed over workers
  int heuristic_calls = 0;
  int heuristic_rows = 0;
  int actions_simulated = 0;
  /// Completed and truncated roll-outs in index order.
  std::vector<RolloutRecord> rollouts;

  [[nodiscard]] const RolloutRecord* best() const;
};

/// The root of a search: the model task (the planner's Worlds are rebuilt only when the model —
/// objects and region, see same_model — changes), the state to plan from, how many actions the
/// episode has taken (for the timeout rule), and the seed.
struct SearchRoot {
  const Task* task = nullptr;
  const WorldSnapshot* snapshot = nullptr;
  int actions_taken = 0;
  std::uint64_t seed = 0;
  /// Evaluation instead of search: every roll-out starts with this action (clipped as a sampled
  /// one would be) and samples the rest from the policy, so the mean of the roll-outs' scores
  /// estimates the action's value with no selection bias (rhp tune-budget's decision quality).
  /// Null: a search, every action sampled.
  const Action* first_action = nullptr;
};

class Planner {
 public:
  /// Called after each wave with the best-so-far (on the searching thread, between waves).
  using WaveCallback = std::function<void(const SearchResult&)>;

  /// `heuristic` is used by worker 0; workers 1.. use clones. Throws std::invalid_argument for
  /// bad options.
  Planner(std::unique_ptr<Heuristic> heuristic, const SimConfig& sim,
          const PlannerOptions& options);
  ~Planner();
  Planner(const Planner&) = delete;
  Planner& operator=(const Planner&) = delete;

  /// Runs the search until `stop` says so. The returned reference stays valid until the next
  /// call. Throws std::invalid_argument for a root without task/snapshot or a snapshot that does
  /// not fit the task; rethrows a worker's exception.
  const SearchResult& search(const SearchRoot& root, const ActionSpace& space,
                             const TerminationCondition& stop,
                             const WaveCallback& on_wave = nullptr);

  [[nodiscard]] const PlannerOptions& options() const { return options_; }
  [[nodiscard]] const SimConfig& sim_config() const { return sim_; }
  /// Worlds built so far (N per distinct task); for tests of the once-per-task rule.
  [[nodiscard]] int worlds_built() const { return worlds_built_; }

 private:
  struct Lane;
  struct Worker;
  class Pool;

  void prepare_lanes(const Task& task);
  void run_wave_per_worker(Worker& worker);
  void reset_lanes(Worker& worker);
  void step_lanes(Worker& worker, int t);
  void evaluate_lanes(Worker& worker, const std::vector<Lane*>& lanes, bool unbatched);
  void finish_lane(Lane& lane, bool bootstrap);
  void collect_wave();
  void update_best();
  void count_rollouts();
  bool stop_requested(Worker& worker);

  SimConfig sim_;
  PlannerOptions options_;
  std::vector<std::unique_ptr<Lane>> lanes_;
  std::vector<std::unique_ptr<Worker>> workers_;
  std::unique_ptr<Pool> pool_;
  Task task_;
  bool have_task_ = false;
  int worlds_built_ = 0;

  // Frozen per search (read by workers without locks).
  const WorldSnapshot* root_snapshot_ = nullptr;
  const ActionSpace* space_ = nullptr;
  const TerminationCondition* stop_ = nullptr;
  int actions_taken_ = 0;
  std::uint64_t seed_ = 0;
  const Action* first_action_ = nullptr;
  int wave_ = 0;
  int index_limit_ = 0;
  std::atomic<bool> abort_{false};
  std::atomic<int> completed_{0};
  std::atomic<int> stop_reason_{0};

  SearchResult result_;
};

/// RHP as an Agent (`rhp eval --planner rhp`): one Planner, one search per decision.
/// Budget 0: a count-limited search of exactly `rollouts` roll-outs (deterministic). Budget B>0:
/// waves of `rollouts` until B ms have passed (anytime), at most options.max_rollouts.
class RhpAgent final : public Agent {
 public:
  RhpAgent(std::unique_ptr<Heuristic> heuristic, const SimConfig& sim,
           const PlannerOptions& options, double budget_ms);
  [[nodiscard]] std::string name() const override;
  /// Plans from the observation's exact state if it has one (exact execution), else from the
  /// model in the observed scene (World::snapshot_of_scene, real_to_sim.h).
  Decision decide(const Observation& observation, const ActionSpace& space, std::uint64_t seed,
                  int decision_index) override;
  [[nodiscard]] const SearchResult& last_result() const { return *last_; }
  [[nodiscard]] Planner& planner() { return planner_; }

  /// The seed of decision `decision_index` of an episode seeded `seed`.
  static std::uint64_t decision_seed(std::uint64_t seed, int decision_index);

 private:
  std::string heuristic_name_;
  Planner planner_;
  double budget_ms_;
  const SearchResult* last_ = nullptr;
  WorldSnapshot root_;  ///< the last real-to-sim root
};

}  // namespace rhp::sim
