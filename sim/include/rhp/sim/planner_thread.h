#pragma once
// The planner thread: a long-lived thread that runs RHP searches on request and publishes their
// results for a real-time control thread, which never waits for it.
//
// Contract (who owns what, which calls may block):
//  - The PlannerThread owns its thread, its Planner (worker pool, Worlds, heuristic clones) and
//    two triple buffers (rhp/lockfree/triple_buffer.h): requests (control -> planner) and
//    results (planner -> control). All slots are allocated in the constructor.
//  - `submit(request)` — called by ONE producer thread (the control thread). Wait-free: it copies
//    the request into a preallocated slot (no allocation while the scene has at most
//    `max_objects` objects), publishes it with one atomic exchange and posts a semaphore
//    (sem_post: a non-blocking syscall). A request not yet taken by the planner is replaced and
//    counted as dropped.
//  - Submission policy: a new request preempts the running search — which then stops at its next
//    check (before its next action) and publishes no final result (stale) — only if its root
//    changed materially from the previous request's (another model, the action count, the jaw or
//    grasp, or any object or the tool moved by more than material_position_m / turned by more
//    than material_yaw_rad), or if it is due no later than the running search. Otherwise the
//    running search finishes to its own deadline and publishes its final result, and the new
//    request starts right after (counted as deferred). So re-submitting an unchanged scene (every
//    camera frame) cannot starve a search, while a changed scene or a more urgent request is
//    served at once.
//  - `poll()` — called by ONE consumer thread (the control thread or the executive). Wait-free,
//    never allocates:
//    returns the newest result (best-so-far after each wave, then the final one), or nullptr
//    before the first. The pointed-to result stays valid and unchanged until the next poll().
//    Results carry their request id: the consumer ignores results of requests it superseded.
//  - `cancel()` — any thread, wait-free: the running search (if any) stops at its next check and
//    publishes its best-so-far as final with stop = kCancelled.
//  - `stats()` — any thread, wait-free (relaxed counters).
//  - Constructor and destructor may block and allocate (thread start/join); the destructor
//    cancels the running search and joins. Nothing else here blocks the caller.
//  - The search runs on the planner thread (and its pool's helper threads); keep those off the
//    real-time core.
//  - Time: request deadlines, queue and search times and publish stamps are int64 ns on the
//    clock given in PlannerThreadOptions (the process's one time base, rhp/lockfree/clock.h):
//    on a ManualClock the deadlines pass when the caller moves virtual time.

#include <semaphore.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

#include "rhp/lockfree/clock.h"
#include "rhp/lockfree/triple_buffer.h"
#include "rhp/sim/planner.h"

namespace rhp::sim {

struct PlanRequest {
  static constexpr std::int64_t kNoDeadline = TerminationCondition::kNoDeadline;
  std::uint64_t id = 0;  ///< chosen by the caller, echoed in results (use increasing ids)
  Task task;
  WorldSnapshot snapshot;
  int actions_taken = 0;  ///< actions the episode has taken (timeout rule)
  std::uint64_t seed = 0;
  /// Absolute deadline, ns on the planner thread's clock. kNoDeadline: a count-limited search of
  /// N roll-outs. With a deadline: waves of N roll-outs until it (anytime).
  std::int64_t deadline_ns = kNoDeadline;
  std::int64_t submitted_ns = 0;  ///< set by submit(), on the planner thread's clock
};

/// Fixed-size summary of one completed roll-out (for display on the control side).
struct RolloutSummary {
  int index = -1;
  Action first_action;
  double score = 0.0;
  int length = 0;  ///< actions simulated
  Outcome outcome = Outcome::kRunning;
  bool bootstrapped = false;
  bool truncated = false;       ///< cut short by the stop (see planner.h)
  double final_target_x = 0.0;  ///< predicted target position after the roll-out (m)
  double final_target_y = 0.0;
  double final_gripper_x = 0.0;
  double final_gripper_y = 0.0;
  /// The predicted scene after this roll-out's first action (s_1), so that a caller asking
  /// ahead needs no re-simulation; valid if has_after_first (PlannerOptions::
  /// keep_predicted_states).
  bool has_after_first = false;
  SceneState after_first;
};

struct PlanResult {
  std::uint64_t request_id = 0;
  bool valid = false;    ///< false only for the initial, never-published slot
  bool final = false;    ///< the search ended; false: best-so-far after a wave
  bool fallback = true;  ///< no roll-out completed: action is the policy's root sample
  Action action;
  /// The predicted scene after `action` (the best roll-out's s_1); valid if has_prediction (not
  /// for a fallback result, nor without PlannerOptions::keep_predicted_states).
  bool has_prediction = false;
  SceneState predicted;
  double score = 0.0;
  int best_index = -1;
  int rollouts_completed = 0;
  int rollouts_truncated = 0;
  int waves = 0;
  StopReason stop = StopReason::kNone;
  double queue_ms = 0.0;          ///< submit -> search start
  double search_ms = 0.0;         ///< search start -> this publish
  bool deadline_missed = false;   ///< published after the request's deadline
  std::int64_t published_ns = 0;  ///< on the planner thread's clock
  /// Per roll-out summaries in index order, at most PlannerThreadOptions::max_summaries.
  std::vector<RolloutSummary> rollouts;
  /// Every completed or truncated roll-out of the last wave started (indexes from (waves - 1) * N),
  /// whatever max_summaries: which roll-outs a wave cut short by the stop kept, which no count
  /// says and a replay must re-run (the recording's `last_wave`).
  struct LastWaveRollout {
    int index = -1;
    int length = 0;  ///< actions simulated
    bool truncated = false;
  };
  std::vector<LastWaveRollout> last_wave;
};

struct PlannerThreadOptions {
  int max_objects = 16;     ///< request slots are preallocated for this many objects
  int max_summaries = 256;  ///< result slots hold at most this many roll-out summaries
  /// Time base of deadlines and stamps; must outlive the thread. nullptr: the process's
  /// monotonic clock.
  const lockfree::Clock* clock = nullptr;
  /// Submission policy thresholds (see the contract): m, rad.
  double material_position_m = 0.005;
  double material_yaw_rad = 0.05;
};

struct PlannerThreadStats {
  std::uint64_t requests_submitted = 0;
  std::uint64_t requests_overwritten = 0;  ///< replaced before the planner took them
  std::uint64_t requests_deferred = 0;     ///< left waiting until the running search ended
  std::uint64_t searches_started = 0;
  std::uint64_t searches_stale = 0;  ///< stopped because a newer request arrived
  std::uint64_t searches_cancelled = 0;
  std::uint64_t results_published = 0;
  std::uint64_t final_results_published = 0;
  std::uint64_t deadlines_missed = 0;
};

class PlannerThread {
 public:
  /// Starts the thread. Throws std::invalid_argument for bad options (see Planner).
  PlannerThread(std::unique_ptr<Heuristic> heuristic, const SimConfig& sim, ActionSpaceKind space,
                const PlannerOptions& planner, const PlannerThreadOptions& options = {});
  ~PlannerThread();
  PlannerThread(const PlannerThread&) = delete;
  PlannerThread& operator=(const PlannerThread&) = delete;

  /// See the contract. Returns true if an unread older request was dropped.
  bool submit(const PlanRequest& request);
  [[nodiscard]] const PlanResult* poll() noexcept;
  void cancel() noexcept;
  [[nodiscard]] PlannerThreadStats stats() const noexcept;

 private:
  void run();
  void publish(const SearchResult& result, const PlanRequest& request, std::int64_t started_ns,
               bool final, StopReason reason);
  /// Whether `next` differs materially from `previous` (submission policy).
  [[nodiscard]] bool changed_materially(const PlanRequest& previous, const PlanRequest& next) const;
  /// Planner thread: whether the fresh request preempts the running search due at `deadline_ns`.
  [[nodiscard]] bool fresh_request_preempts(std::int64_t deadline_ns) const noexcept;

  SimConfig sim_;
  std::unique_ptr<ActionSpace> space_;
  Planner planner_;
  PlannerThreadOptions options_;
  const lockfree::Clock& clock_;
  lockfree::TripleBuffer<PlanRequest> requests_;
  lockfree::TripleBuffer<PlanResult> results_;
  sem_t wake_{};
  std::atomic<bool> stopping_{false};
  CancelToken shutdown_;
  std::atomic<std::uint64_t> cancel_epoch_{0};
  // Producer side: the previous request, for the material-change test (capacity reserved).
  PlanRequest previous_;
  bool have_previous_ = false;
  // Written by submit() before it publishes; read by the planner's stop predicate.
  std::atomic<bool> fresh_material_{true};
  std::atomic<std::int64_t> fresh_deadline_ns_{PlanRequest::kNoDeadline};

  std::atomic<std::uint64_t> requests_submitted_{0};
  std::atomic<std::uint64_t> requests_overwritten_{0};
  std::atomic<std::uint64_t> requests_deferred_{0};
  std::atomic<std::uint64_t> searches_started_{0};
  std::atomic<std::uint64_t> searches_stale_{0};
  std::atomic<std::uint64_t> searches_cancelled_{0};
  std::atomic<std::uint64_t> results_published_{0};
  std::atomic<std::uint64_t> final_results_published_{0};
  std::atomic<std::uint64_t> deadlines_missed_{0};

  std::thread thread_;  ///< last member: starts after everything above is built
};

}  // namespace rhp::sim
