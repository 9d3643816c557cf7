#pragma once
// CANopen master for the arm's CiA 402 drives: NMT, SYNC producer, one RPDO (controlword +
// target position) and two TPDOs (statusword + position actual; velocity actual) per drive,
// heartbeat consumer and producer (the drives supervise the master), EMCY consumer, a CiA 402
// state machine per drive, SDO start-up configuration. Units: raw int32 encoder counts and
// counts/s; scaling to radians/metres is the arm layer's business (hal/arm).
//
// ---- Threads and who calls what ----
// * The real-time control thread owns the "RT" API below. It calls cycle() once per control
//   period, right after waking at its absolute deadline, and set_target()/command()/
//   request_fault_reset()/drive()/state()/fault() around it. These never block, never allocate,
//   never lock, never log synchronously (events go through an SPSC queue). They are NOT
//   thread-safe: one thread only.
// * Any other thread may call configure()/configure_async() and the SDO calls. They run on the
//   master's own worker thread, over a second bus object (so SDO/NMT traffic never touches the
//   RT socket) and may block for up to the SDO/boot timeouts. configure may run while cycle()
//   runs: a drive is supervised (timeouts, faults, RPDOs) only once its configuration finished.
// * The master's logger thread turns RT events into log lines for the LogSink (default stderr).
// * faulted_any_thread() may be read from any thread.
//
// ---- Time ----
// The master reads the injected Clock (rhp/lockfree/clock.h), the process's one time base: once
// per cycle() for everything the RT side supervises (heartbeat, TPDO and NMT timeouts, the
// master's own heartbeat schedule). Wire in the clock the control loop sleeps on; a ManualClock
// makes every supervision timeout a deterministic function of the time the caller sets.
// Set-up waits on the worker thread (boot-up, SDO round trips, the mode display poll) bound
// real I/O on the service bus and use the system's monotonic clock (std::chrono::steady_clock,
// CLOCK_MONOTONIC): they are not part of a replayable session.
//
// ---- One cycle (cycle()) ----
//  1. drains received frames (at most kMaxFramesPerCycle): TPDOs, heartbeats, EMCY, error frames.
//     At most kMaxErrorFramesPerCycle error frames are processed in full (events, log); the rest
//     of a flood is only counted (error_frames_suppressed()) and folded into the bus state, so
//     a bus-off among them is never lost. Bus-off clears only when the controller reports a
//     state change back to error active (CAN_ERR_RESTARTED or CAN_ERR_CRTL_ACTIVE), never
//     because some data frame arrived;
//  2. checks per supervised drive: heartbeat timeout, NMT state, TPDO timeout
//     (pdo_timeout_cycles x sync period), statusword fault, leaving operation enabled uninvited;
//     and the bus: bus-off, repeated transmit failures;
//  3. any fault latches the master in kFaulted: from the same cycle on, every drive gets the
//     quick-stop controlword (0x02, the drive decelerates on its quick-stop ramp and holds) and
//     target = its own position actual; set_target() is ignored until a fault reset;
//  4. sends one RPDO per supervised drive (controlword from the 402 state machine towards the
//     commanded goal; target = the latched set_target() value only in operation enabled, else
//     position actual), then SYNC. Drives latch RPDOs on SYNC and answer with TPDOs, which the
//     next cycle() reads. The first RPDO after a drive's configuration always carries the
//     quick-stop controlword 0x0002 (never enables; an enabled drive stops and holds) and, as
//     target, the position actual read from 0x6064 by SDO at the end of its configuration;
//  5. sends the master's heartbeat (0x700 + master_node_id, operational) when it is due
//     (every master_heartbeat_ms). Each drive consumes it (0x1016) and, if it stops for
//     master_heartbeat_timeout_ms (daemon killed, control loop stalled), performs its
//     communication-loss reaction (0x6007, quick stop by default) on its own.
//
// ---- EMCY policy (classify_emcy in codec.h) ----
// Error code class 0x00 ("error reset"): logged. Error register bits 0-5 set: an error, the cell
// stops (FaultCause::kEmcy). Register bits 0-5 clear: a warning, logged and counted
// (DriveStatus::emcy_warnings), the cell goes on.
//
// Fault reaction latency, by construction (cycles counted from the first cycle in which the
// evidence is on the bus): EMCY, drive fault statusword, bus-off: 1 cycle; lost TPDOs:
// pdo_timeout_cycles + 1; lost heartbeat: heartbeat_timeout_ms / sync period + 1. Drive side,
// lost master: master_heartbeat_timeout_ms after the last master heartbeat.

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <initializer_list>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "rhp/hal/can/bus.h"
#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/canopen/cia402.h"
#include "rhp/hal/canopen/codec.h"
#include "rhp/hal/canopen/sdo_client.h"
#include "rhp/lockfree/clock.h"
#include "rhp/lockfree/spsc_queue.h"

namespace rhp::hal::can {
class CanLogger;
}

namespace rhp::hal::canopen {

/// Set-up failure (boot-up missing, SDO abort or timeout, wrong device type, ...).
class CanopenError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class FaultCause : std::uint8_t {
  kNone,
  kHeartbeatTimeout,  ///< no heartbeat within heartbeat_timeout_ms
  kNmtStateLost,      ///< heartbeat says the drive is not operational
  kPdoTimeout,        ///< no TPDO within pdo_timeout_cycles sync periods
  kEmcy,              ///< emergency with a non-zero error code (code = EMCY error code)
  kDriveFault,        ///< statusword reports fault / fault reaction (code = statusword)
  kDriveLeftEnabled,  ///< drive left operation enabled while it was commanded enabled
  kDriveRebooted,     ///< boot-up heartbeat from a configured drive: needs configure() again
  kBusOff,            ///< CAN controller bus-off
  kTxFailure,         ///< sends failing (interface down)
};
[[nodiscard]] const char* to_string(FaultCause cause);

struct FaultInfo {
  FaultCause cause = FaultCause::kNone;
  int drive = -1;           ///< index into config.drives, -1 for the bus
  std::uint32_t code = 0;   ///< cause-specific (EMCY code, statusword, NMT state)
  std::uint64_t cycle = 0;  ///< cycle() count when it was raised
};

/// What the master knows about one drive (updated by cycle()).
struct DriveStatus {
  Cia402State state = Cia402State::kUnknown;
  std::uint16_t statusword = 0;
  std::int32_t position_counts = 0;   ///< 0x6064 position actual
  std::int32_t velocity_cps = 0;      ///< 0x606C velocity actual, counts/s
  NmtState nmt = NmtState::kUnknown;  ///< from the last heartbeat
  bool supervised = false;            ///< configured and started: PDOs flow, timeouts armed
  std::uint16_t controlword = 0;      ///< last sent
  std::int32_t target_counts = 0;     ///< last sent
  std::uint16_t last_emcy_code = 0;
  std::uint8_t last_emcy_register = 0;
  std::uint32_t emcy_warnings = 0;  ///< EMCYs classified as warnings (not faults)
  std::uint64_t tpdo_count = 0;
  std::int64_t last_tpdo_ns = 0;  ///< cycle() time (master's clock) of the last TPDO1
  std::int64_t last_heartbeat_ns = 0;
};

enum class MasterState : std::uint8_t {
  kUnconfigured,  ///< not all drives configured yet
  kOperational,   ///< all drives supervised, no fault
  kFaulted,       ///< a fault latched: quick stop until request_fault_reset() succeeds
};
[[nodiscard]] const char* to_string(MasterState state);

/// One RT-side event, queued for the logger thread. Plain data.
struct MasterEvent {
  enum class Kind : std::uint8_t {
    kFault,
    kFaultCleared,
    kFaultResetRefused,
    kDriveState,
    kEmcy,
    kBusError,
    kHeartbeatState,
    kSupervisionStarted,
    kErrorFramesSuppressed,  ///< code = error frames only counted so far (flood)
  };
  Kind kind = Kind::kFault;
  std::int8_t drive = -1;
  std::uint64_t cycle = 0;
  FaultCause cause = FaultCause::kNone;
  std::uint32_t code = 0;  ///< kEmcy: error code | register << 16 | EmcySeverity << 24
  Cia402State from = Cia402State::kUnknown;
  Cia402State to = Cia402State::kUnknown;
};
[[nodiscard]] std::string describe(const MasterEvent& event, const CanCellConfig& config);

struct CycleResult {
  int frames_received = 0;
  int frames_sent = 0;
  int tx_dropped = 0;               ///< RPDO/SYNC not queued (ENOBUFS), this cycle
  int error_frames = 0;             ///< error frames received this cycle
  int error_frames_suppressed = 0;  ///< of those, beyond kMaxErrorFramesPerCycle: only counted
  bool heartbeat_sent = false;      ///< the master's own heartbeat went out this cycle
  bool faulted = false;
};

class CanopenMaster {
 public:
  using LogSink = std::function<void(const std::string&)>;
  static constexpr int kMaxFramesPerCycle = 256;
  static constexpr int kMaxErrorFramesPerCycle = 8;
  static constexpr std::size_t kMaxDrives = 16;

  /// Takes two bus objects on the same CAN interface: `rt_bus` for the RT path, `service_bus`
  /// for NMT/SDO set-up. Starts the worker and logger threads. `sink` receives log lines (from
  /// the logger and worker threads, serialised); default: stderr. `clock` (must outlive the
  /// master) is the time base of cycle() (see "Time" above).
  CanopenMaster(CanCellConfig config, std::unique_ptr<can::CanBus> rt_bus,
                std::unique_ptr<can::CanBus> service_bus, LogSink sink = {},
                const lockfree::Clock& clock = lockfree::monotonic_clock());
  /// Opens both buses on config.interface with open_bus(selection); with `logger`, every frame
  /// in and out is logged (can-utils format, stamped on the logger's clock). Throws
  /// can::CanError.
  static std::unique_ptr<CanopenMaster> open(
      const CanCellConfig& config, can::BusSelection selection = can::BusSelection::kAuto,
      can::CanLogger* logger = nullptr, LogSink sink = {},
      const lockfree::Clock& clock = lockfree::monotonic_clock());
  /// Stops the worker (after its current job) and the logger thread (after a last drain).
  /// Sends nothing: command a stop and run cycle() before destroying a master of a moving arm.
  ~CanopenMaster();
  CanopenMaster(const CanopenMaster&) = delete;
  CanopenMaster& operator=(const CanopenMaster&) = delete;

  // ---- non-RT API (blocking; runs on the worker thread) ----

  /// NMT reset communication, boot-up wait, SDO configuration and NMT start of every drive, one
  /// after another. Per drive: device type check (0x1000, profile 402); unused PDOs disabled
  /// (bit 31 of the COB-ID in 0x1401-0x1403 and 0x1802-0x1803, read-modify-write; PDOs the
  /// drive does not have are skipped); RPDO1 / TPDO1 / TPDO2 mapping, synchronous; heartbeat
  /// producer time 0x1017; SYNC period 0x1006; abort connection option 0x6007 and quick stop
  /// option 0x605A from the config; consumer heartbeat 0x1016:01 on the master's heartbeat;
  /// mode of operation 0x6060 = 8 (CSP), then 0x6061 polled until it shows 8 (at most
  /// mode_switch_timeout_ms); statusword 0x6041 and position actual 0x6064 read for the first
  /// RPDO. The future throws CanopenError naming drive, step and SDO abort text.
  std::future<void> configure_async();
  /// configure_async().get().
  void configure();
  std::future<SdoResult> sdo_upload(std::uint8_t node, std::uint16_t index, std::uint8_t sub);
  std::future<SdoResult> sdo_download(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                      std::uint32_t value, std::uint8_t size);

  // ---- RT API (one thread; never blocks, never allocates) ----

  /// One control cycle at the clock's current time (read once). See the header comment.
  CycleResult cycle() noexcept;
  /// Latches the CSP target of drive `drive` (index into config().drives) for the next cycle.
  /// Applied only while that drive is in operation enabled and the master is not faulted. The
  /// caller must start from drive(i).position_counts when a drive becomes enabled (no jump
  /// guard here; limits are the arm layer's). Out-of-range indices are ignored.
  void set_target(std::size_t drive, std::int32_t counts) noexcept;
  /// Goal for all drives from the next cycle (ignored while faulted: quick stop then).
  void command(DriveGoal goal) noexcept;
  /// Asks to clear a latched fault in the next cycle. Succeeds only if every cause is gone
  /// (heartbeats and TPDOs fresh, drives operational, bus not off, no rebooted drive); then the
  /// goal becomes kDisabled, drives in Fault get a fault-reset edge, and kFaultCleared is
  /// logged. Otherwise kFaultResetRefused is logged and the fault stays.
  void request_fault_reset() noexcept;
  /// Fault injection for tests of the drives' supervision: stops (false) or resumes (true) the
  /// master's own heartbeat while everything else goes on.
  void set_heartbeat_producer(bool on) noexcept { heartbeat_on_ = on; }

  [[nodiscard]] const DriveStatus& drive(std::size_t i) const noexcept { return status_[i]; }
  [[nodiscard]] std::size_t drive_count() const noexcept { return config_.drives.size(); }
  [[nodiscard]] MasterState state() const noexcept { return state_; }
  [[nodiscard]] bool faulted() const noexcept { return state_ == MasterState::kFaulted; }
  [[nodiscard]] const FaultInfo& fault() const noexcept { return fault_; }
  [[nodiscard]] DriveGoal goal() const noexcept { return goal_; }
  /// True if every drive is supervised and in `state`.
  [[nodiscard]] bool all_in(Cia402State state) const noexcept;
  [[nodiscard]] std::uint64_t cycle_count() const noexcept { return cycle_; }
  /// The bus is off (an error frame said so, and none since said error active again).
  [[nodiscard]] bool bus_off() const noexcept { return bus_off_; }
  /// Error frames beyond kMaxErrorFramesPerCycle in their cycle, since construction.
  [[nodiscard]] std::uint64_t error_frames_suppressed() const noexcept {
    return error_frames_suppressed_;
  }

  // ---- any thread ----
  [[nodiscard]] bool faulted_any_thread() const noexcept {
    return faulted_shared_.load(std::memory_order_acquire);
  }
  [[nodiscard]] const CanCellConfig& config() const noexcept { return config_; }
  [[nodiscard]] const can::BusStats& rt_bus_stats() const noexcept { return rt_bus_->stats(); }
  /// RT events lost because the event ring was full.
  [[nodiscard]] std::size_t events_dropped() const noexcept {
    return static_cast<std::size_t>(events_.dropped());
  }
  [[nodiscard]] const lockfree::Clock& clock() const noexcept { return clock_; }

 private:
  struct DriveRt {  // RT-thread-private per-drive bookkeeping
    std::uint32_t seen_epoch = 0;
    std::int64_t supervision_start_ns = 0;
    bool target_set = false;
    std::int32_t target = 0;
    bool reset_pulse = false;
    int reset_cycles = 0;
    bool rebooted = false;
    bool seen_operational = false;  ///< operational heartbeat since supervision started
    /// Boot-ups received that an NMT reset of ours explains (compared with resets_requested_).
    std::uint32_t bootups_explained = 0;
    Cia402State reported_state = Cia402State::kUnknown;
    bool first_rpdo = false;  ///< the next RPDO is the first since configuration
  };

  void configure_all();                 // worker thread
  void configure_drive(std::size_t i);  // worker thread
  /// Maps one PDO over SDO in the order CiA 301 requires: invalidate the COB-ID, clear the
  /// mapping, write the entries, set their count, set synchronous transmission (every SYNC),
  /// validate the COB-ID. `comm_index` is 0x1400+/0x1800+, `map_index` 0x1600+/0x1A00+.
  void map_pdo(const DriveConfig& d, const char* name, std::uint16_t comm_index,
               std::uint16_t map_index, std::uint32_t cob_id,
               std::initializer_list<std::pair<std::uint32_t, const char*>> entries);
  /// Sets bit 31 of the COB-ID of every PDO in [first, last] that is valid (unused PDOs).
  void disable_pdos(const DriveConfig& d, const char* kind, std::uint16_t first,
                    std::uint16_t last);
  /// Writes 0x6060 = `mode` and polls 0x6061 until it shows `mode`.
  void set_mode(const DriveConfig& d, std::uint8_t mode);
  void sdo_write(const DriveConfig& d, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                 std::uint8_t size, const char* step);
  std::uint32_t sdo_read(const DriveConfig& d, std::uint16_t index, std::uint8_t sub,
                         const char* step);
  void post(std::function<void()> job);
  void worker_loop();
  void logger_loop();
  void log(const std::string& line);

  void handle_frame(const can::CanFrame& frame, std::int64_t now_ns) noexcept;
  /// Bus state from an error frame (bus-off, back to error active); `full` also emits events.
  void handle_error_frame(const can::CanFrame& frame, bool full) noexcept;
  void raise_fault(FaultCause cause, int drive, std::uint32_t code) noexcept;
  void try_fault_reset(std::int64_t now_ns) noexcept;
  void emit(MasterEvent event) noexcept;

  CanCellConfig config_;
  const lockfree::Clock& clock_;
  std::unique_ptr<can::CanBus> rt_bus_;
  std::unique_ptr<can::CanBus> service_bus_;
  LogSink sink_;
  std::mutex sink_mutex_;

  // RT state (RT thread only).
  std::array<DriveStatus, kMaxDrives> status_{};
  std::array<DriveRt, kMaxDrives> rt_{};
  std::array<int, 128> index_of_node_{};  ///< node id -> drive index, -1 if none
  MasterState state_ = MasterState::kUnconfigured;
  FaultInfo fault_;
  DriveGoal goal_ = DriveGoal::kDisabled;
  bool reset_requested_ = false;
  bool bus_off_ = false;
  int consecutive_tx_errors_ = 0;
  std::uint64_t cycle_ = 0;
  bool heartbeat_on_ = true;
  std::int64_t next_heartbeat_ns_ = 0;  ///< 0: send in the first cycle
  std::uint64_t error_frames_suppressed_ = 0;
  std::uint64_t suppressed_reported_cycle_ = 0;
  can::CanErrorInfo last_bus_error_{};

  // Shared between worker and RT thread.
  std::array<std::atomic<std::uint32_t>, kMaxDrives> epoch_{};  ///< 0 = not configured
  /// NMT resets the worker sent per drive, counted before sending: each explains one boot-up, so
  /// the RT side tells a boot-up we caused from a reboot even when a stale pre-reset heartbeat
  /// is still queued on the RT socket behind it.
  std::array<std::atomic<std::uint32_t>, kMaxDrives> resets_requested_{};
  /// Read by SDO at the end of a drive's configuration (before its epoch is published): the
  /// state and position the first RPDO starts from.
  std::array<std::atomic<std::uint16_t>, kMaxDrives> initial_statusword_{};
  std::array<std::atomic<std::int32_t>, kMaxDrives> initial_position_{};
  std::atomic<bool> faulted_shared_{false};
  lockfree::SpscQueue<MasterEvent, 1024> events_;

  // Worker.
  std::uint32_t next_epoch_ = 1;  ///< worker thread only
  std::unique_ptr<SdoClient> sdo_;
  std::mutex jobs_mutex_;
  std::condition_variable jobs_cv_;
  std::deque<std::function<void()>> jobs_;
  bool stop_ = false;
  std::thread worker_;
  std::thread logger_;
};

}  // namespace rhp::hal::canopen
