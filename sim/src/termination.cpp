#include "rhp/sim/termination.h"

#include <algorithm>
#include <stdexcept>

namespace rhp::sim {

const char* to_string(StopReason reason) {
  switch (reason) {
    case StopReason::kNone:
      return "none";
    case StopReason::kRolloutLimit:
      return "rollout-limit";
    case StopReason::kDeadline:
      return "deadline";
    case StopReason::kCancelled:
      return "cancelled";
    case StopReason::kPredicate:
      return "predicate";
  }
  return "unknown";
}

TerminationCondition::TerminationCondition() {
  tokens_.push_back(own_);
}

TerminationCondition TerminationCondition::rollout_limit(int count) {
  if (count < 0) throw std::invalid_argument("rollout_limit: count must be >= 0");
  TerminationCondition c;
  c.rollout_limit_ = count;
  return c;
}

TerminationCondition TerminationCondition::deadline_ns(std::int64_t when_ns,
                                                       const lockfree::Clock& clock) {
  TerminationCondition c;
  c.deadline_ns_ = when_ns;
  c.clock_ = &clock;
  return c;
}

TerminationCondition TerminationCondition::deadline(Clock::time_point when) {
  if (when == Clock::time_point::max()) return TerminationCondition();
  // Through the distance from now, so nothing assumes what epoch steady_clock counts from.
  const std::int64_t now_ns = lockfree::monotonic_now_ns();
  const std::int64_t left_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(when - Clock::now()).count();
  const std::int64_t when_ns = left_ns >= kNoDeadline - now_ns ? kNoDeadline : now_ns + left_ns;
  return deadline_ns(when_ns, lockfree::monotonic_clock());
}

TerminationCondition TerminationCondition::budget(Clock::duration budget) {
  return deadline(Clock::now() + budget);
}

TerminationCondition TerminationCondition::budget_ms(double ms) {
  return budget(std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double, std::milli>(std::max(ms, 0.0))));
}

TerminationCondition TerminationCondition::cancelled_by(const CancelToken& token) {
  TerminationCondition c;
  c.tokens_.push_back(token);
  return c;
}

TerminationCondition TerminationCondition::predicate(std::function<bool()> predicate) {
  if (!predicate) throw std::invalid_argument("TerminationCondition::predicate: empty function");
  TerminationCondition c;
  c.predicates_.push_back(std::move(predicate));
  return c;
}

TerminationCondition TerminationCondition::operator|(const TerminationCondition& other) const {
  TerminationCondition c;
  c.tokens_.insert(c.tokens_.end(), tokens_.begin(), tokens_.end());
  c.tokens_.insert(c.tokens_.end(), other.tokens_.begin(), other.tokens_.end());
  c.predicates_ = predicates_;
  c.predicates_.insert(c.predicates_.end(), other.predicates_.begin(), other.predicates_.end());
  if (has_deadline() && other.has_deadline() && clock_ != other.clock_)
    throw std::invalid_argument("TerminationCondition: deadlines on two different clocks");
  c.deadline_ns_ = std::min(deadline_ns_, other.deadline_ns_);
  c.clock_ = has_deadline() ? clock_ : other.clock_;
  c.rollout_limit_ = std::min(rollout_limit_, other.rollout_limit_);
  return c;
}

StopReason TerminationCondition::check(int rollouts_completed) const {
  for (const CancelToken& t : tokens_)
    if (t.cancelled()) return StopReason::kCancelled;
  if (deadline_ns_ != kNoDeadline && clock_->now_ns() >= deadline_ns_) return StopReason::kDeadline;
  if (rollouts_completed >= rollout_limit_) return StopReason::kRolloutLimit;
  for (const auto& p : predicates_)
    if (p()) return StopReason::kPredicate;
  return StopReason::kNone;
}

}  // namespace rhp::sim
