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
//
// Continuous execution (the executive's task mode, set_continuous(true)): the end of each
// trajectory is a boundary at which the next one should be queued already. At the boundary the
// control thread takes the next trajectory without blocking; if none is ready (or the one queued
// is rejected) it holds the last setpoint — the previous trajectory's goal, reached at rest —
// and counts one planner miss, then counts every further cycle it holds until a trajectory
// starts. Outside continuous mode an empty queue is simply idle, not a miss.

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
  /// Trajectories accepted by submit(), by every producer so far (one at a time); readable
  /// from any thread. Everything submitted has ended when completed() + rejected() == submitted().
  [[nodiscard]] std::uint64_t submitted() const noexcept {
    return submitted_.load(std::memory_order_acquire);
  }
  /// A producer that submitted n trajectories knows all are done when
  /// completed() + rejected() == n.

  /// Turns continuous execution on or off (any thread; takes effect at the next cycle).
  void set_continuous(bool on) noexcept { continuous_.store(on, std::memory_order_relaxed); }
  /// Boundaries passed in continuous mode without a ready trajectory (any thread).
  [[nodiscard]] std::uint64_t planner_misses() const noexcept {
    return planner_misses_.load(std::memory_order_acquire);
  }
  /// Cycles held after a planner miss until the next trajectory started (any thread).
  [[nodiscard]] std::uint64_t held_cycles() const noexcept {
    return held_cycles_.load(std::memory_order_relaxed);
  }
  /// Time of sample 0 of the last started trajectory on the loop's clock (ns; its sample k is
  /// due at that + k periods), valid once started() > 0. Published before started() counts it:
  /// a reader that sees started() == n reads the start of trajectory n or a later one.
  [[nodiscard]] std::int64_t last_start_ns() const noexcept {
    return last_start_ns_.load(std::memory_order_acquire);
  }
  /// When the last started trajectory's final setpoint is due (ns, the loop's clock: its start
  /// plus its cycle count in periods), valid once started() > 0; published with last_start_ns().
  [[nodiscard]] std::int64_t last_end_ns() const noexcept {
    return last_end_ns_.load(std::memory_order_acquire);
  }
  /// The control period the last started trajectory runs on (ns), valid once started() > 0.
  [[nodiscard]] std::int64_t period_ns() const noexcept {
    return period_ns_.load(std::memory_order_acquire);
  }

  // --- RT side (the control thread) ---
  /// The setpoint for this cycle. Never allocates or blocks. `ok` is false if IK failed on an
  /// unvalidated trajectory; the previous setpoint is then held and the motion aborted.
  [[nodiscard]] const hal::arm::JointVector& step(const CycleContext& context, bool& ok) noexcept;
  /// Replaces the held setpoint (e.g. with the measured position after enable) and drops the
  /// active trajectory (counted completed) and every queued one (counted rejected: planned from
  /// the hold being replaced). RT side only.
  void reset_hold(const hal::arm::JointVector& q) noexcept;
  [[nodiscard]] const hal::arm::JointVector& setpoint() const noexcept { return setpoint_; }
  [[nodiscard]] bool active() const noexcept { return active_; }

 private:
  /// RT side: a cycle without an active trajectory (continuous-mode miss accounting).
  void count_idle_cycle() noexcept;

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
  std::atomic<std::uint64_t> submitted_{0};
  std::atomic<std::uint64_t> rejected_{0};
  std::atomic<bool> continuous_{false};
  bool boundary_open_ = false;  ///< RT side: a trajectory ended, its successor not taken yet
  bool starving_ = false;       ///< RT side: holding after a miss
  std::atomic<std::uint64_t> planner_misses_{0};
  std::atomic<std::uint64_t> held_cycles_{0};
  std::atomic<std::int64_t> last_start_ns_{0};
  std::atomic<std::int64_t> last_end_ns_{0};
  std::atomic<std::int64_t> period_ns_{0};
};

}  // namespace rhp::rt
