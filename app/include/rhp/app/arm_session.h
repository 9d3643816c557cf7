#pragma once
// Wiring of one arm session for tools and the daemon: the cell description, the bus-load check,
// the CANopen master (+ optional can-utils log), the ArmController on a ControlLoop thread, and
// blocking operator actions (enable, home, move, ...) built on the controller's wait-free API.
// One clock (ArmSessionOptions::clock) is wired into the loop, the master, the RT log and the
// CAN log: the session's single time base.
//
// Threads: the constructor and every method run on the operator thread; the loop thread is the
// only one touching the master's RT API. Operator methods wait by polling snapshots every few ms
// and throw ArmSessionError on timeout, fault or refusal (MotionRefused passes through).

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "rhp/hal/arm/arm_config.h"
#include "rhp/hal/can/can_log.h"
#include "rhp/hal/canopen/bus_load.h"
#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/canopen/master.h"
#include "rhp/lockfree/clock.h"
#include "rhp/rt/arm_controller.h"
#include "rhp/rt/control_loop.h"
#include "rhp/rt/rt_log.h"

namespace rhp::app {

class ArmSessionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ArmSessionOptions {
  std::string config_path;  ///< cell description (can:, drives:, arm:)
  std::string iface;        ///< overrides can.interface when not empty
  /// Overrides arm.control.rate_hz. The master's SYNC period always equals the control period;
  /// at a faster rate than can.sync_period_us the TPDO timeout (in cycles) is scaled to keep its
  /// duration.
  std::optional<double> rate_hz;
  std::optional<rt::RtSettings> rt;  ///< overrides arm.rt
  std::string can_log_path;          ///< can-utils log of every frame; empty = none
  /// On the loopback bus (no wire, no bitrate) a configuration over the bus-load limit is run
  /// anyway with a warning; on SocketCAN it is always refused.
  bool allow_overload_on_loopback = false;
  std::function<void(const std::string&)> log;  ///< operator-side messages; default stderr
  /// When set and true, waiting operator calls give up with ArmSessionError("cancelled").
  const std::atomic<bool>* cancel = nullptr;
  /// Called on the operator thread with every snapshot the session reads (also inside its
  /// waits), e.g. to publish the arm's state or watch the loop's liveness. Must not call back.
  std::function<void(const rt::ArmSnapshot&)> on_snapshot;
  /// The session's time base (must outlive the session); nullptr: the process's monotonic clock.
  lockfree::Clock* clock = nullptr;
};

class ArmSession {
 public:
  /// Loads and validates the configuration, checks the bus load (hal::canopen::BusLoadError when
  /// refused),
  /// opens the master. Does not start the loop.
  explicit ArmSession(const ArmSessionOptions& options);
  ~ArmSession();  ///< stops the loop (quick stop if enabled) if still running
  ArmSession(const ArmSession&) = delete;
  ArmSession& operator=(const ArmSession&) = delete;

  /// Starts the control thread, then configures the drives (NMT, SDO; blocking, off the RT path).
  void start();
  /// Waits for a fresh snapshot (at most `timeout_s`).
  [[nodiscard]] rt::ArmSnapshot snapshot(double timeout_s = 1.0);
  void enable(double timeout_s = 2.0);
  void disable(double timeout_s = 2.0);
  void fault_reset(double timeout_s = 2.0);
  /// Joint move to the configured home (lift to the working height) at `speed_fraction` of limits.
  void home(double speed_fraction = 0.5, double timeout_s = 60.0);
  /// Plans (MotionRefused before any motion) and executes one action; waits for its end.
  void move(const scene::CellAction& action, double timeout_s = 60.0);
  /// Queues an action without waiting; returns the planned trajectory.
  hal::arm::Trajectory submit(const scene::CellAction& action);
  /// Waits until every submitted trajectory finished.
  void wait_motion(double timeout_s);
  /// Waits until every joint's measured position is within `tolerance` (rad or m) of the setpoint.
  void settle(double tolerance = 1e-3, double timeout_s = 2.0);
  /// Stops the loop and returns its statistics.
  const rt::LoopStats& stop();

  [[nodiscard]] rt::ControlLoop& loop() noexcept { return *loop_; }
  [[nodiscard]] const hal::arm::ArmConfig& arm_config() const noexcept { return arm_; }
  [[nodiscard]] const hal::canopen::CanCellConfig& can_config() const noexcept { return can_; }
  [[nodiscard]] const hal::canopen::BusLoad& bus_load() const noexcept { return bus_load_; }
  [[nodiscard]] bool loopback() const noexcept { return loopback_; }
  [[nodiscard]] hal::canopen::CanopenMaster& master() noexcept { return *master_; }
  [[nodiscard]] const rt::ArmController& controller() const noexcept { return *controller_; }
  [[nodiscard]] rt::ArmController& controller() noexcept { return *controller_; }
  /// The session's time base.
  [[nodiscard]] lockfree::Clock& clock() noexcept { return clock_; }
  [[nodiscard]] double rate_hz() const noexcept { return rate_hz_; }

  /// Multi-line human-readable status: master state, fault, per joint 402 state, counts, value.
  [[nodiscard]] std::string describe(const rt::ArmSnapshot& s) const;

 private:
  void wait_for(const std::function<bool(const rt::ArmSnapshot&)>& done, double timeout_s,
                const char* what, bool fail_on_fault = true);
  void say(const std::string& line) const;

  ArmSessionOptions options_;
  lockfree::Clock& clock_;
  hal::arm::ArmConfig arm_;
  hal::canopen::CanCellConfig can_;
  double rate_hz_ = 250.0;
  hal::canopen::BusLoad bus_load_;
  bool loopback_ = false;
  std::unique_ptr<hal::can::CanLogger> can_logger_;
  std::unique_ptr<rt::RtLog> rt_log_;
  std::unique_ptr<hal::canopen::CanopenMaster> master_;
  std::unique_ptr<rt::ArmController> controller_;
  std::unique_ptr<rt::ControlLoop> loop_;
  hal::arm::JointVector plan_from_{};  ///< goal of the last submitted trajectory
  rt::ArmSnapshot last_;
  bool running_ = false;
};

}  // namespace rhp::app
