#include "rhp/rt/arm_motion.h"

#include <cmath>

namespace rhp::rt {

using hal::arm::JointVector;
using hal::arm::kJointCount;

ArmMotion::ArmMotion(const hal::arm::ArmModel& model, const JointVector& initial,
                     double max_start_jump) noexcept
    : model_(model), max_start_jump_(max_start_jump), setpoint_(initial) {}

bool ArmMotion::submit(const hal::arm::Trajectory& trajectory) noexcept {
  if (!queue_.try_push(trajectory)) return false;
  submitted_.fetch_add(1, std::memory_order_acq_rel);
  return true;
}

void ArmMotion::reset_hold(const JointVector& q) noexcept {
  if (active_) {
    active_ = false;
    completed_.fetch_add(1, std::memory_order_acq_rel);
  }
  // Queued trajectories were planned from the hold being replaced (a fault stopped the arm
  // somewhere else): refused, as a start away from the held setpoint would be, before they can
  // run into the new hold. current_ is free here and holds each while it is dropped.
  while (queue_.try_pop(current_)) rejected_.fetch_add(1, std::memory_order_acq_rel);
  boundary_open_ = false;
  starving_ = false;
  setpoint_ = q;
}

void ArmMotion::count_idle_cycle() noexcept {
  if (!continuous_.load(std::memory_order_relaxed)) {
    boundary_open_ = false;
    starving_ = false;
    return;
  }
  if (boundary_open_) {
    boundary_open_ = false;
    starving_ = true;
    planner_misses_.fetch_add(1, std::memory_order_acq_rel);
  }
  if (starving_) held_cycles_.fetch_add(1, std::memory_order_relaxed);
}

const JointVector& ArmMotion::step(const CycleContext& context, bool& ok) noexcept {
  ok = true;
  if (!active_) {
    if (queue_.try_pop(current_)) {
      bool matches = true;
      for (std::size_t i = 0; i < kJointCount; ++i) {
        if (std::fabs(current_.start()[i] - setpoint_[i]) > max_start_jump_) {
          matches = false;
        }
      }
      if (!matches) {
        rejected_.fetch_add(1, std::memory_order_acq_rel);
        count_idle_cycle();
        return setpoint_;
      }
      active_ = true;
      boundary_open_ = false;
      starving_ = false;
      // This cycle executes sample 1 (sample 0 is the start, i.e. the held setpoint).
      start_period_index_ = context.period_index - 1;
      period_s_ = static_cast<double>(context.period_ns) * 1e-9;
      const std::int64_t start_ns = context.deadline_ns - context.period_ns;
      last_end_ns_.store(
          start_ns + static_cast<std::int64_t>(current_.cycle_count(period_s_)) * context.period_ns,
          std::memory_order_release);
      last_start_ns_.store(start_ns, std::memory_order_release);
      period_ns_.store(context.period_ns, std::memory_order_release);
      started_.fetch_add(1, std::memory_order_acq_rel);
    } else {
      count_idle_cycle();
      return setpoint_;
    }
  }
  const double t = static_cast<double>(context.period_index - start_period_index_) * period_s_;
  JointVector q{};
  if (!current_.setpoint(t, setpoint_, q)) {
    ok = false;
    active_ = false;
    completed_.fetch_add(1, std::memory_order_acq_rel);
    return setpoint_;
  }
  setpoint_ = q;
  if (t >= current_.duration()) {
    active_ = false;
    boundary_open_ = true;
    completed_.fetch_add(1, std::memory_order_acq_rel);
  }
  return setpoint_;
}

}  // namespace rhp::rt
