#pragma once
// The executive: the non-real-time thread between the planner and the control thread.
//
// What it owns (DESIGN "the system"):
//  - Ask-ahead: while action k executes, it requests the decision for action k+1 from the scene
//    the planner predicted after action k, due `lead_ns` before action k ends (the end is the
//    control side's own schedule: the start stamp of the executing trajectory plus its cycles),
//    but never less than `min_budget_ns` after the request.
//  - Checks: each ranked candidate, best first (at most `max_candidates`), is turned into a
//    cell-frame action from the arm's pose at the end of action k (scene::to_cell_action; the
//    arm is position-controlled, so that is where the tool will be) and planned as a joint
//    trajectory (hal::arm::plan_action: reach, workspace, joint limits, joint velocity and
//    acceleration). As in the planner's model, a target beyond the workspace rectangle is
//    clamped to it; a turn the wrist cannot make is tried the other way round (the parallel
//    jaw is symmetric under a half turn). The first the arm accepts is used; refused ones are
//    counted.
//  - Handoff: the trajectory goes to the control thread through ArmMotion's wait-free SPSC queue
//    (rhp::lockfree); at the boundary the control thread takes it without blocking, or holds and
//    counts a planner miss on its side (arm_motion.h, continuous mode).
//  - After a miss, when every trajectory has ended, and at the start of a task: it re-plans from
//    the actual (observed) scene, due `replan_budget_ns` after the request, judging that scene
//    first (rhp/scene/judgement.h): success, a drop or the action limit end the task.
//
// Threads: step() and start_task() run on one thread (the executive's own, start()/join(), or a
// test's; start_task() before start()); stop_task(), request_stop() and stats() may be called
// from any thread. Nothing here runs on, or waits for, the control
// thread: the executive reads the control side's atomic counters only. Time is the injected
// clock (the process's one time base): on a ManualClock every deadline follows virtual time.

#include <array>
#include <atomic>
#include <cstdint>
#include <exception>
#include <thread>
#include <vector>

#include "rhp/hal/arm/arm_config.h"
#include "rhp/lockfree/clock.h"
#include "rhp/rt/arm_motion.h"
#include "rhp/rt/decision_source.h"
#include "rhp/scene/judgement.h"

namespace rhp::rt {

struct ExecutiveConfig {
  /// A predicted-state decision is due this long before the executing action ends (ns).
  std::int64_t lead_ns = 100'000'000;
  /// A predicted-state decision is due at most this long after its request (ns), even when the
  /// action ends later: the search stops there and leaves the planner's core idle until the
  /// next request. 0: due `lead_ns` before the action ends, however long that is.
  std::int64_t ask_ahead_budget_ns = 0;
  /// A decision from the actual scene is due this long after its request (ns).
  std::int64_t replan_budget_ns = 300'000'000;
  /// No request is due sooner than this after it is made (ns); <= replan_budget_ns.
  std::int64_t min_budget_ns = 20'000'000;
  /// The executive thread's wake-up period (ns).
  std::int64_t poll_period_ns = 2'000'000;
  /// Ranked candidates checked against the arm per decision, best first (>= 1).
  int max_candidates = 8;
  scene::JudgementRules rules;
  /// CPUs the executive thread runs on (empty: affinity left alone); never the control CPU.
  std::vector<int> cpus;
};

/// When an ask-ahead decision requested at `now_ns`, for an action that ends at `action_ends_ns`,
/// is due: `lead_ns` before the end, at most `ask_ahead_budget_ns` after asking (0: no limit),
/// and never sooner than `min_budget_ns` after asking. The executive's rule, also what
/// rhp tune-budget predicts with.
[[nodiscard]] std::int64_t ask_ahead_deadline_ns(const ExecutiveConfig& config,
                                                 std::int64_t action_ends_ns,
                                                 std::int64_t now_ns) noexcept;

/// kNoFeasibleAction: kMaxRefusedDecisions decisions in a row from the actual scene had no
/// candidate the arm accepts (the arm holds; the operator decides).
enum class TaskState {
  kIdle,
  kRunning,
  kSucceeded,
  kDropped,
  kTimedOut,
  kNoFeasibleAction,
  kRejected,  ///< the control side rejected a trajectory (its start was not the held setpoint)
  kStopped
};
[[nodiscard]] const char* to_string(TaskState state) noexcept;

struct ExecutiveStats {
  std::uint64_t ask_ahead_requests = 0;      ///< requests from a predicted scene
  std::uint64_t replan_requests = 0;         ///< requests from the actual scene
  std::uint64_t decisions = 0;               ///< final decisions taken for the awaited request
  std::uint64_t stale_decisions = 0;         ///< decisions for a superseded request, ignored
  std::uint64_t late_decisions = 0;          ///< decisions flagged past their deadline
  std::uint64_t candidates_refused = 0;      ///< candidates the arm refused (MotionRefused)
  std::uint64_t fallbacks = 0;               ///< decisions executed with a candidate below the best
  std::uint64_t decisions_refused = 0;       ///< decisions without any candidate the arm accepts
  std::uint64_t trajectories_submitted = 0;  ///< the task's actions handed to the control side
  std::uint64_t handoff_full = 0;            ///< the handoff refused a trajectory (never expected)
  std::uint64_t planner_misses = 0;          ///< control-side misses seen during the task
  TaskState state = TaskState::kIdle;
};

class Executive {
 public:
  static constexpr int kMaxRefusedDecisions = 3;

  /// `decisions`, `scenes`, `motion` and `clock` must outlive the executive; `motion` is the
  /// control thread's (the executive is its only producer). `control_period_s` is the control
  /// loop's period (trajectories are checked on its grid). Throws std::invalid_argument for a bad
  /// config.
  Executive(const ExecutiveConfig& config, const hal::arm::ArmConfig& arm, double control_period_s,
            DecisionSource& decisions, SceneSource& scenes, ArmMotion& motion,
            lockfree::Clock& clock);
  ~Executive();
  Executive(const Executive&) = delete;
  Executive& operator=(const Executive&) = delete;

  /// Begins a task with the arm holding at `held` (the control side's current setpoint, no
  /// trajectory of anyone else's queued or running): the first decision comes from the actual
  /// scene. Turns the control side's continuous mode on.
  /// `actions_before`: actions of this task already executed (a task resumed after a pause),
  /// counted towards the action limit.
  void start_task(const hal::arm::JointVector& held, int actions_before = 0);
  /// Ends the task at the next step(): no further trajectories (a queued one still executes),
  /// continuous mode off. Any thread (an atomic flag).
  void stop_task() noexcept { stop_task_requested_.store(true, std::memory_order_release); }

  /// One pass: notice control-side progress and misses, take a decision, check and hand over a
  /// trajectory, make the next request. Never blocks on the planner or the control thread.
  void step();

  /// Runs step() every poll_period_ns on a thread of its own (placed on config.cpus) until
  /// request_stop(); join() rethrows what the thread threw.
  void start();
  void request_stop() noexcept { stop_requested_.store(true, std::memory_order_relaxed); }
  void join();

  [[nodiscard]] ExecutiveStats stats() const noexcept;

 private:
  /// One trajectory of the task handed to the control side (ring of recent ones).
  struct Handed {
    hal::arm::JointVector goal{};
    std::uint64_t cycles = 0;  ///< control cycles from its start to its last setpoint
    bool has_prediction = false;
    scene::SceneState predicted;
    scene::ToolAction action;  ///< the candidate's action (tool frame at its start)
  };
  static constexpr std::size_t kRing = 4;

  enum class Awaiting { kNothing, kActual, kAskAhead };

  void request_from_actual(std::uint64_t executed, std::int64_t now_ns);
  void request_ask_ahead(std::uint64_t executing, std::int64_t now_ns);
  void take_decision(const Decision& decision);
  /// The candidate as a trajectory from plan_from_, false if the arm refuses it (also with the
  /// target clamped into the workspace and the jaw's half-turn alternative).
  [[nodiscard]] bool plan_candidate(const scene::PlanarPose& tool_in_cell,
                                    const scene::ToolAction& tool_action,
                                    hal::arm::Trajectory& out) const;
  void finish(TaskState state);
  [[nodiscard]] Handed& handed(std::uint64_t n) { return ring_[n % kRing]; }

  ExecutiveConfig config_;
  hal::arm::ArmConfig arm_;
  double period_s_;
  DecisionSource& decisions_;
  SceneSource& scenes_;
  ArmMotion& motion_;
  lockfree::Clock& clock_;

  // Executive thread only.
  std::array<Handed, kRing> ring_{};
  hal::arm::JointVector plan_from_{};        ///< where the next trajectory starts
  std::atomic<std::uint64_t> submitted_{0};  ///< this task's trajectories handed over
  int actions_before_ = 0;
  int refused_in_a_row_ = 0;  ///< decisions from the actual scene without an accepted candidate
  std::uint64_t started_base_ = 0;  ///< control-side counters at the task's start
  std::uint64_t completed_base_ = 0;
  std::uint64_t rejected_base_ = 0;
  std::uint64_t misses_seen_ = 0;
  std::uint64_t next_request_id_ = 1;
  std::uint64_t awaited_id_ = 0;
  Awaiting awaiting_ = Awaiting::kNothing;
  std::uint64_t asked_ahead_for_ = 0;  ///< trajectory whose successor was last asked for
  scene::SceneState observed_;
  scene::SceneState observed_start_;  ///< scratch of request_ask_ahead
  Decision decision_;

  std::atomic<std::uint64_t> ask_ahead_requests_{0};
  std::atomic<std::uint64_t> replan_requests_{0};
  std::atomic<std::uint64_t> decisions_taken_{0};
  std::atomic<std::uint64_t> stale_decisions_{0};
  std::atomic<std::uint64_t> late_decisions_{0};
  std::atomic<std::uint64_t> candidates_refused_{0};
  std::atomic<std::uint64_t> fallbacks_{0};
  std::atomic<std::uint64_t> decisions_refused_{0};
  std::atomic<std::uint64_t> handoff_full_{0};
  std::atomic<std::uint64_t> planner_misses_{0};
  std::atomic<TaskState> state_{TaskState::kIdle};

  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> stop_task_requested_{false};
  std::thread thread_;
  std::exception_ptr error_;
};

}  // namespace rhp::rt
