#pragma once
// rt's DecisionSource over sim's PlannerThread: the wiring that lets the executive (rt, which
// links neither sim nor the heuristic) ask the RHP planner for decisions.
//
//  - request(): the planner's root is the request's scene plus priors (sim/real_to_sim.h): the
//    model task holds the observed shapes with prior masses and frictions (planner_model_task),
//    the root state is that model at the observed poses, at rest. The request's deadline becomes
//    the search's deadline (same clock); the seed of request id k is derived from (seed, k).
//  - poll(): the final result of the newest request only (best-so-far results and results of
//    superseded requests are not decisions), once. Candidates are the roll-outs' distinct first
//    actions, ranked by the best score of a roll-out starting with each, each with the scene the
//    planner predicted after it (rank_candidates).
//  - Threads: the planner thread and its workers are created with the constructing thread
//    temporarily placed on `cpus` (rt::set_thread_cpus), so they, and the threads they start
//    (a learned heuristic's intra-op threads), inherit that set and stay off the control CPU.
//    Their number is PlannerOptions::threads (bounded by the config's range). request() and
//    poll() are called by one thread (the executive) and never block on the search.

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "rhp/app/daemon_config.h"
#include "rhp/lockfree/clock.h"
#include "rhp/rt/decision_source.h"
#include "rhp/sim/planner_thread.h"
#include "rhp/sim/real_to_sim.h"

namespace rhp::app {

struct PlannerServiceOptions {
  sim::SimConfig sim;
  sim::ActionSpaceKind space = sim::ActionSpaceKind::kDiscrete;
  sim::PlannerOptions planner;
  /// Prior of an object whose id is not in priors_by_id.
  sim::ObjectPrior default_prior;
  std::map<std::int32_t, sim::ObjectPrior> priors_by_id;
  /// CPUs of the planner thread and its workers; empty: the constructing thread's own set.
  std::vector<int> cpus;
  std::uint64_t seed = 1;
  /// Time base of the deadlines (the process's one clock); nullptr: the monotonic clock.
  const lockfree::Clock* clock = nullptr;
  int max_candidates = 16;
};

/// The planner service rhpd runs for the cell file at `cell_path` (its `settings`): the cell's
/// gripper in the planner's model, the action space, N, H, threads, the task seed and the
/// candidate count. Shared with `rhp replay`, which rebuilds the planner from a session's
/// recorded cell file. Throws config::ConfigError for a bad gripper section.
[[nodiscard]] PlannerServiceOptions cell_planner_options(const DaemonSettings& settings,
                                                         const std::string& cell_path);

/// The planner's model of an observed scene as the planner service builds it:
/// model_task_from_scene, with the poses a model's Worlds are built at (every object's and the
/// tool's) at the table's origin. A root places everything anyway (World::snapshot_of_scene),
/// but ODE keeps the rounding of the build poses (the fingers' slider joints hold their frames
/// relative to the palm as built), and the planner keeps its Worlds while the model is
/// unchanged (same_model, poses aside): built at the observed poses of whichever request came
/// first, a search would depend in its last bits on requests before it (also unrecorded,
/// superseded ones). At one build pose a decision is a function of its own request, which is
/// what lets `rhp replay` reproduce any recorded decision alone. Throws as
/// model_task_from_scene.
[[nodiscard]] sim::Task planner_model_task(const sim::SceneState& root,
                                           const std::vector<sim::ObjectPrior>& priors);

/// Ranked candidates of a planner result: one per distinct first action, in order of the best
/// score among the roll-outs that start with it (ties: lower roll-out index first), at most
/// `max_candidates`. A result without roll-outs (fallback) gives its one action, unpredicted.
[[nodiscard]] std::vector<rt::Candidate> rank_candidates(const sim::PlanResult& result,
                                                         int max_candidates);

/// Request-to-decision times of the delivered decisions (ms, on the source's clock).
struct DecisionTiming {
  std::uint64_t delivered = 0;
  double last_ms = 0.0;
  double total_ms = 0.0;
};

class PlannerDecisionSource final : public rt::DecisionSource {
 public:
  /// Throws std::invalid_argument for bad options, rt::RtSetupError if `cpus` cannot be applied.
  PlannerDecisionSource(std::unique_ptr<sim::Heuristic> heuristic,
                        const PlannerServiceOptions& options);

  /// Throws std::invalid_argument for a root the planner cannot model (no objects, the first
  /// not the target).
  void request(const rt::DecisionRequest& request) override;
  [[nodiscard]] bool poll(rt::Decision& out) override;

  ~PlannerDecisionSource() override;

  /// The priors of the objects of the next requests (a new task's catalogue). Caller's thread.
  void set_priors(std::map<std::int32_t, sim::ObjectPrior> priors_by_id);
  /// Cancels the running search (a stopped task). Caller's thread.
  void cancel();
  /// Fault injection for tests of the runtime: poll() delivers nothing before `until_ns` (on
  /// the source's clock), as if the planner stalled; 0 ends it. Any thread.
  void hold_decisions_until(std::int64_t until_ns) noexcept;

  [[nodiscard]] sim::PlannerThreadStats stats() const noexcept { return thread_->stats(); }
  /// The planner's result behind the last delivered decision (its roll-outs, for pictures).
  [[nodiscard]] const sim::PlanResult& last_delivered() const noexcept { return last_delivered_; }
  [[nodiscard]] const DecisionTiming& timing() const noexcept { return timing_; }
  /// The request behind the last delivered decision, as the runtime made it (for the session
  /// recording: what a replay re-plans), and the seed and priors the planner used for it.
  [[nodiscard]] const rt::DecisionRequest& last_delivered_request() const noexcept {
    return delivered_request_;
  }
  [[nodiscard]] std::uint64_t last_delivered_seed() const noexcept { return delivered_seed_; }
  [[nodiscard]] const std::vector<sim::ObjectPrior>& last_delivered_priors() const noexcept {
    return delivered_priors_;
  }
  /// Ask-ahead requests re-rooted on the observation at the executing action's start.
  [[nodiscard]] std::uint64_t rerooted() const noexcept { return rerooted_; }
  /// The options it was built with (the planner's N, for the recording's roll-out set).
  [[nodiscard]] const PlannerServiceOptions& options() const noexcept { return options_; }

 private:
  [[nodiscard]] const lockfree::Clock& clock() const;

  PlannerServiceOptions options_;
  std::unique_ptr<sim::PlannerThread> thread_;
  sim::PlanRequest scratch_;
  std::vector<sim::ObjectPrior> priors_;
  std::uint64_t awaited_id_ = 0;
  std::uint64_t delivered_id_ = 0;
  sim::PlanResult last_delivered_;
  rt::DecisionRequest awaited_request_;  ///< the request of awaited_id_
  std::vector<sim::ObjectPrior> awaited_priors_;
  rt::DecisionRequest delivered_request_;  ///< the request of delivered_id_
  std::uint64_t delivered_seed_ = 0;
  std::vector<sim::ObjectPrior> delivered_priors_;
  std::unique_ptr<sim::World> reroot_world_;  ///< the planner's model, for re-rooting
  sim::Task reroot_model_;
  std::uint64_t rerooted_ = 0;
  std::int64_t requested_ns_ = 0;  ///< when the awaited request was made
  DecisionTiming timing_;
  std::atomic<std::int64_t> hold_until_ns_{0};
};

}  // namespace rhp::app
