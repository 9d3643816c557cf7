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

#include <atomic>
#include <chrono>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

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
  /// Stops at an absolute steady-clock time.
  static TerminationCondition deadline(Clock::time_point when);
  /// Stops `budget` after now.
  static TerminationCondition budget(Clock::duration budget);
  static TerminationCondition budget_ms(double ms);
  /// Stops when `token` is cancelled.
  static TerminationCondition cancelled_by(const CancelToken& token);
  /// Stops when `predicate()` returns true (thread-safe, non-blocking: see the contract above).
  static TerminationCondition predicate(std::function<bool()> predicate);

  /// Stops when either stops: earliest deadline, smallest roll-out limit, all tokens/predicates.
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
  [[nodiscard]] bool has_deadline() const { return deadline_ != Clock::time_point::max(); }
  [[nodiscard]] Clock::time_point deadline_time() const { return deadline_; }

 private:
  CancelToken own_;
  std::vector<CancelToken> tokens_;  ///< includes own_
  std::vector<std::function<bool()>> predicates_;
  Clock::time_point deadline_ = Clock::time_point::max();
  int rollout_limit_ = kNoRolloutLimit;
};

}  // namespace rhp::sim
