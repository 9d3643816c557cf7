#pragma once
// When an anytime search stops: one copyable predicate that combines a deadline, an external
// cancel, a roll-out count and arbitrary "good enough" tests (the model is OMPL's
// PlannerTerminationCondition). The search never chooses its own budget: it asks this predicate.
//
// Contract:
//  - Copies share their cancel flags: `terminate()` on any copy stops every search that holds a
//    copy (and every condition combined from it with `|`).
//  - `check` is cheap (a clock read, a few relaxed atomic loads, the custom predicates) and is
//    called by roll-out workers concurrently, between actions: custom predicates must be
//    thread-safe and must not block.
//  - Copying, combining and constructing may allocate; `check` and `terminate` do not.
//  - A deadline is an absolute time on a Clock (rhp/lockfree/clock.h, the process's one time
//    base): the planner thread's requests carry deadlines on the clock it was given, so a
//    replay or a test on virtual time (ManualClock) decides when the search stops. The
//    steady_clock overloads are for callers that time themselves on the system's monotonic
//    clock; they convert to it.

#include <atomic>
#include <chrono>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

#include "rhp/lockfree/clock.h"

namespace rhp::sim {

/// Why a search stopped (or kNone: keep going).
enum class StopReason { kNone, kRolloutLimit, kDeadline, kCancelled, kPredicate };
const char* to_string(StopReason reason);

/// A shared cancel flag: copies refer to the same flag.
class CancelToken {
 public:
  CancelToken() : flag_(std::make_shared<std::atomic<bool>>(false)) {}
  void cancel() const noexcept { flag_->store(true, std::memory_order_release); }
  void reset() const noexcept { flag_->store(false, std::memory_order_release); }
  [[nodiscard]] bool cancelled() const noexcept { return flag_->load(std::memory_order_acquire); }

 private:
  std::shared_ptr<std::atomic<bool>> flag_;
};

class TerminationCondition {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr int kNoRolloutLimit = std::numeric_limits<int>::max();

  /// Never stops by itself: only `terminate()` (or the search's own storage cap) stops it.
  TerminationCondition();

  /// Stops once `count` roll-outs are complete. The search starts no roll-out with an index
  /// >= count, so a count-limited search runs exactly roll-outs 0 .. count-1.
  static TerminationCondition rollout_limit(int count);
  static constexpr std::int64_t kNoDeadline = std::numeric_limits<std::int64_t>::max();

  /// Stops once `clock` reads `when_ns` or later (kNoDeadline: never). `clock` must outlive
  /// every copy.
  static TerminationCondition deadline_ns(std::int64_t when_ns, const lockfree::Clock& clock);
  /// Stops at an absolute steady-clock time (converted to the process's monotonic clock).
  static TerminationCondition deadline(Clock::time_point when);
  /// Stops `budget` after now, on the process's monotonic clock.
  static TerminationCondition budget(Clock::duration budget);
  static TerminationCondition budget_ms(double ms);
  /// Stops when `token` is cancelled.
  static TerminationCondition cancelled_by(const CancelToken& token);
  /// Stops when `predicate()` returns true (thread-safe, non-blocking: see the contract above).
  static TerminationCondition predicate(std::function<bool()> predicate);

  /// Stops when either stops: earliest deadline, smallest roll-out limit, all tokens/predicates.
  /// Throws std::invalid_argument if both have deadlines on different clocks.
  [[nodiscard]] TerminationCondition operator|(const TerminationCondition& other) const;

  /// kNone while the search may go on, else the first reason that holds (cancel, deadline,
  /// roll-out limit, predicate — in this order).
  [[nodiscard]] StopReason check(int rollouts_completed) const;
  [[nodiscard]] bool operator()(int rollouts_completed) const {
    return check(rollouts_completed) != StopReason::kNone;
  }
  /// Makes every copy of this condition report kCancelled.
  void terminate() const noexcept { own_.cancel(); }

  [[nodiscard]] int max_rollouts() const { return rollout_limit_; }
  [[nodiscard]] bool has_deadline() const { return deadline_ns_ != kNoDeadline; }
  /// The deadline on clock(); kNoDeadline without one.
  [[nodiscard]] std::int64_t deadline_ns() const { return deadline_ns_; }
  /// Time left until the deadline on its clock, ns (negative once passed; kNoDeadline without).
  [[nodiscard]] std::int64_t remaining_ns() const {
    return has_deadline() ? deadline_ns_ - clock_->now_ns() : kNoDeadline;
  }
  /// The clock the deadline is on.
  [[nodiscard]] const lockfree::Clock& clock() const { return *clock_; }

 private:
  CancelToken own_;
  std::vector<CancelToken> tokens_;  ///< includes own_
  std::vector<std::function<bool()>> predicates_;
  std::int64_t deadline_ns_ = kNoDeadline;
  const lockfree::Clock* clock_ = &lockfree::monotonic_clock();
  int rollout_limit_ = kNoRolloutLimit;
};

}  // namespace rhp::sim
