#pragma once
// Executes planned arm trajectories on the control thread.
//
// A non-RT thread plans (hal::arm::plan_action / plan_joint_move, which may allocate and throw)
// and submits the finished Trajectory through a wait-free queue; the control cycle calls step()
// once per cycle to get the joint setpoint. Trajectory time follows the loop's deadline grid
// (CycleContext::period_index), so skipped periods advance the motion by real time instead of
// stretching it. Between trajectories the last setpoint is held.
//
// Safety: a submitted trajectory whose start differs from the setpoint being held by more than
// `max_start_jump` (rad or m, per joint) is rejected on the RT side and counted, so a stale plan
// can never make the setpoint jump.

#include <atomic>
#include <cstdint>

#include "rhp/hal/arm/trajectory.h"
#include "rhp/lockfree/spsc_queue.h"
#include "rhp/rt/control_loop.h"

namespace rhp::rt {

class ArmMotion {
 public:
  ArmMotion(const hal::arm::ArmModel& model, const hal::arm::JointVector& initial,
            double max_start_jump = 1e-3) noexcept;

  // --- non-RT producer (one thread) ---
  /// Queues a trajectory; false when the queue (4 deep) is full.
  [[nodiscard]] bool submit(const hal::arm::Trajectory& trajectory) noexcept;
  /// Trajectories started / ended (reached their end or aborted) / rejected (start mismatch);
  /// readable from any thread.
  [[nodiscard]] std::uint64_t completed() const noexcept {
    return completed_.load(std::memory_order_acquire);
  }
  [[nodiscard]] std::uint64_t rejected() const noexcept {
    return rejected_.load(std::memory_order_acquire);
  }
  [[nodiscard]] std::uint64_t started() const noexcept {
    return started_.load(std::memory_order_acquire);
  }
  /// A producer that submitted n trajectories knows all are done when
  /// completed() + rejected() == n.

  // --- RT side (the control thread) ---
  /// The setpoint for this cycle. Never allocates or blocks. `ok` is false if IK failed on an
  /// unvalidated trajectory; the previous setpoint is then held and the motion aborted.
  [[nodiscard]] const hal::arm::JointVector& step(const CycleContext& context, bool& ok) noexcept;
  /// Replaces the held setpoint (e.g. with the measured position after enable) and drops the
  /// active trajectory. RT side only.
  void reset_hold(const hal::arm::JointVector& q) noexcept;
  [[nodiscard]] const hal::arm::JointVector& setpoint() const noexcept { return setpoint_; }
  [[nodiscard]] bool active() const noexcept { return active_; }

 private:
  hal::arm::ArmModel model_;
  double max_start_jump_;
  lockfree::SpscQueue<hal::arm::Trajectory, 4> queue_;
  hal::arm::Trajectory current_;
  bool active_ = false;
  std::uint64_t start_period_index_ = 0;
  double period_s_ = 0.0;
  hal::arm::JointVector setpoint_{};
  std::atomic<std::uint64_t> started_{0};
  std::atomic<std::uint64_t> completed_{0};
  std::atomic<std::uint64_t> rejected_{0};
};

}  // namespace rhp::rt
