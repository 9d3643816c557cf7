#pragma once
// The arm's control cycle: joint setpoints from ArmMotion, scaled to drive counts, streamed through
// the CANopen master (hal/canopen/master.h), one master.cycle() per control period.
//
// Threads. on_cycle() runs on the control thread (the master's RT API is used only there). Any one
// other thread (the "operator": CLI, daemon) sends requests (enable, disable, quick stop, fault
// reset) and submits trajectories through wait-free queues (every request counts, in order),
// and reads the newest snapshot through a latest-value mailbox (only the current state counts:
// a queue would hand the operator old snapshots first and, when full, drop the newest, so an
// operator that polled rarely would act on a state from seconds earlier).
//
// Behaviour per cycle:
//  1. apply queued requests to the master (command / request_fault_reset);
//  2. while every drive is in operation enabled: the setpoint comes from ArmMotion; on the cycle
//     the drives become enabled the held setpoint is set to the measured position first (no jump);
//     otherwise the held setpoint follows the measured position and any active motion is dropped;
//  3. set_target() for each drive, then master.cycle(): RPDOs + SYNC out, TPDOs in, timeouts
//     checked on the master's clock (wire the loop's clock into the master: one time base);
//  4. a snapshot (drive states, positions, setpoint, master state, fault) is written to the
//     mailbox for the operator; faults and state changes go to the RT log.
// A setpoint that cannot be converted to drive counts commands a quick stop.
//
// Joints map to drives by name: config `drives:` must name shoulder, elbow, wrist, lift and
// gripper (any order, any node ids).

#include <array>
#include <cstdint>

#include "rhp/hal/arm/arm_config.h"
#include "rhp/hal/canopen/master.h"
#include "rhp/lockfree/latest_mailbox.h"
#include "rhp/lockfree/spsc_queue.h"
#include "rhp/rt/arm_motion.h"
#include "rhp/rt/control_loop.h"
#include "rhp/rt/rt_log.h"

namespace rhp::rt {

enum class ArmRequest : std::uint8_t { kEnable, kDisable, kQuickStop, kFaultReset };

struct ArmSnapshot {
  std::uint64_t cycle = 0;
  hal::canopen::MasterState master = hal::canopen::MasterState::kUnconfigured;
  hal::canopen::FaultInfo fault;
  std::array<hal::canopen::Cia402State, hal::arm::kJointCount> states{};
  std::array<std::int32_t, hal::arm::kJointCount> position_counts{};
  hal::arm::JointVector measured{};  ///< rad / m, from position actual
  hal::arm::JointVector setpoint{};  ///< rad / m, last commanded (or held) setpoint
  bool all_enabled = false;
  bool motion_active = false;
};

/// Sees every completed cycle on the control thread, e.g. a session recorder's telemetry producer
/// or a benchmark's latency histograms. Keeps the control thread's contract: no allocation, no
/// lock, no blocking, no I/O.
class CycleObserver {
 public:
  virtual ~CycleObserver() = default;
  /// After the cycle's snapshot was published; `snapshot` is that snapshot.
  virtual void on_cycle_end(const CycleContext& context, const ArmSnapshot& snapshot) noexcept = 0;
};

class ArmController final : public ControlCycle {
 public:
  /// Throws std::invalid_argument if the master's drives do not name the five joints.
  ArmController(const hal::arm::ArmConfig& arm, hal::canopen::CanopenMaster& master,
                RtLog* log = nullptr);

  // ---- operator thread ----
  [[nodiscard]] bool request(ArmRequest r) noexcept { return requests_.try_push(r); }
  [[nodiscard]] bool submit(const hal::arm::Trajectory& t) noexcept { return motion_.submit(t); }
  /// Copies the newest snapshot, the one of the last completed cycle, into `out`. False (and
  /// `out` untouched) if no cycle completed since the last successful call.
  [[nodiscard]] bool latest(ArmSnapshot& out) noexcept { return snapshots_.read(out); }
  [[nodiscard]] const ArmMotion& motion() const noexcept { return motion_; }
  /// The producer side of the motion queue, for the one producer that owns it while it runs (the
  /// executive during a task; the operator's submit() otherwise, never both at once).
  [[nodiscard]] ArmMotion& motion() noexcept { return motion_; }
  /// Cycles in which a setpoint could not be converted or IK failed (each commanded a quick stop).
  [[nodiscard]] std::uint64_t setpoint_failures() const noexcept {
    return setpoint_failures_.load(std::memory_order_relaxed);
  }

  /// Control cycles completed (any thread, wait-free): a liveness signal that needs no snapshot
  /// reader, e.g. for a daemon's watchdog.
  [[nodiscard]] std::uint64_t cycles_completed() const noexcept {
    return cycles_completed_.load(std::memory_order_relaxed);
  }

  /// Installs `observer` (nullptr: none). Set-up time only, before the loop starts: the control
  /// thread reads it without synchronisation. The observer must outlive the loop.
  void set_cycle_observer(CycleObserver* observer) noexcept { observer_ = observer; }

  // ---- control thread ----
  [[nodiscard]] CycleStatus on_cycle(const CycleContext& context) noexcept override;
  /// Commands a quick stop if any drive is enabled and sends it with one last master cycle.
  void on_stop(StopReason reason) noexcept override;

 private:
  [[nodiscard]] hal::arm::JointVector measured() const noexcept;

  hal::arm::ArmModel model_;
  hal::canopen::CanopenMaster& master_;
  RtLog* log_;
  std::array<std::size_t, hal::arm::kJointCount> drive_of_joint_{};
  ArmMotion motion_;
  lockfree::SpscQueue<ArmRequest, 16> requests_;
  lockfree::LatestMailbox<ArmSnapshot> snapshots_;
  bool was_enabled_ = false;
  hal::canopen::MasterState last_master_state_ = hal::canopen::MasterState::kUnconfigured;
  std::atomic<std::uint64_t> setpoint_failures_{0};
  std::atomic<std::uint64_t> cycles_completed_{0};
  CycleObserver* observer_ = nullptr;
};

}  // namespace rhp::rt
