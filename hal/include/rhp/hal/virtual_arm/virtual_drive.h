#pragma once
// One emulated CiA 402 servo drive: the CANopen slave side of one node of the virtual arm.
//
// An honest implementation of the other side of the master, sharing only the codec: NMT slave
// (boot-up, pre-operational / operational / stopped, reset node / communication), SDO server
// (expedited) over an object dictionary that validates PDO (re)mapping the CiA 301 way, PDOs
// driven by their mapping entries (synchronous transmission types only), heartbeat producer
// (0x1017), EMCY producer, the CiA 402 state machine, and joint dynamics in cyclic synchronous
// position mode: the position follows the target through a first-order lag (lag_s) limited in
// velocity and acceleration and clamped to software limits; quick stop and fault reaction
// decelerate at max_accel_cps2; a following error beyond its window faults the drive (EMCY 0x8611).
//
// The drive supervises the master: heartbeat consumer 0x1016 (one entry; monitoring starts with
// the first heartbeat after the entry is written, CiA 301). On a timeout it sends EMCY 0x8130
// (error register generic + communication) and performs the communication-loss reaction of
// 0x6007 (0 none, 1 fault, 2 disable voltage, 3 quick stop; default 1) on a powered drive (ready
// to switch on .. quick stop active; a drive in switch on disabled only reports); the same
// reaction applies when NMT leaves operational while operation is enabled. The heartbeat of
// the master coming back clears the communication error (EMCY 0x0000), not the 402 state. Quick
// stop follows 0x605A (accepted: 2 ramp then switch on disabled, 6 ramp and stay in quick stop
// active holding position; others are refused with abort 0x06090030), decelerating at 0x6085. A
// write of 0x6060 shows in 0x6061 only mode_switch_ms later (sim config), so masters must poll. All
// times are CLOCK_MONOTONIC ns given by the caller.

#include <cstdint>
#include <string>
#include <vector>

#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/canopen/cia402.h"
#include "rhp/hal/canopen/codec.h"
#include "rhp/hal/virtual_arm/object_dictionary.h"

namespace rhp::hal::virtual_arm {

using canopen::CanFrame;

class VirtualDrive {
 public:
  VirtualDrive(const canopen::DriveConfig& config, std::int64_t now_ns);

  /// Power-on: sends the boot-up message and enters pre-operational.
  void power_on(std::int64_t now_ns, std::vector<CanFrame>& out);
  /// Handles one frame from the bus (any COB-ID; ignores what is not for this node).
  void handle(const CanFrame& frame, std::int64_t now_ns, std::vector<CanFrame>& out);
  /// Time-driven work: dynamics, fault reaction, heartbeat production.
  void tick(std::int64_t now_ns, std::vector<CanFrame>& out);
  /// Next time tick() has something to do (heartbeat due), for the caller's poll timeout.
  [[nodiscard]] std::int64_t next_due_ns() const;

  // Fault injection.
  void set_heartbeat_stopped(bool stopped) { heartbeat_stopped_ = stopped; }
  void set_sdo_silent(bool silent) { sdo_silent_ = silent; }
  /// Time from a 0x6060 write until 0x6061 shows the new mode (default: sim.mode_switch_ms).
  void set_mode_switch_ms(int ms) { mode_switch_ms_ = ms; }
  /// Sends an EMCY without changing state (a warning when `error_register` bits 0-5 are clear).
  void send_emcy(std::uint16_t code, std::uint8_t error_register, std::vector<CanFrame>& out);
  /// Raises a drive fault with EMCY `code` (fault reaction, then Fault; a fault reset clears it).
  void inject_fault(std::uint16_t code, std::int64_t now_ns, std::vector<CanFrame>& out);
  /// Power cycle: reset node (application and communication), boot-up.
  void reboot(std::int64_t now_ns, std::vector<CanFrame>& out);

  [[nodiscard]] std::uint8_t node() const { return config_.node_id; }
  [[nodiscard]] const std::string& name() const { return config_.name; }
  [[nodiscard]] canopen::NmtState nmt() const { return nmt_; }
  [[nodiscard]] canopen::Cia402State state() const { return state_; }
  [[nodiscard]] double position() const { return position_; }
  [[nodiscard]] double velocity() const { return velocity_; }
  [[nodiscard]] std::int32_t target() const { return target_; }
  [[nodiscard]] bool heartbeat_stopped() const { return heartbeat_stopped_; }
  [[nodiscard]] bool sdo_silent() const { return sdo_silent_; }
  [[nodiscard]] const ObjectDictionary& od() const { return od_; }
  /// The master's heartbeat is missing (consumer timed out, none received since).
  [[nodiscard]] bool master_lost() const { return consumer_lost_; }
  /// CLOCK_MONOTONIC time of the last consumer timeout (0 if none).
  [[nodiscard]] std::int64_t master_lost_at_ns() const { return consumer_lost_at_ns_; }
  [[nodiscard]] std::uint32_t master_timeouts() const { return consumer_timeouts_; }

 private:
  struct PdoMap {
    std::uint16_t comm_index;  ///< 0x1400.. / 0x1800..
    std::uint16_t map_index;   ///< 0x1600.. / 0x1A00..
    bool receive;              ///< RPDO
    std::uint32_t sync_count = 0;
  };

  void build_od();
  void handle_nmt(const canopen::NmtRequest& req, std::int64_t now_ns, std::vector<CanFrame>& out);
  void handle_sdo(const canopen::SdoMessage& msg, std::int64_t now_ns, std::vector<CanFrame>& out);
  void on_heartbeat(const canopen::Heartbeat& hb, std::int64_t now_ns, std::vector<CanFrame>& out);
  void check_consumer(std::int64_t now_ns, std::vector<CanFrame>& out);
  /// The 0x6007 reaction; with `emcy`, first an EMCY `code` with the communication bit.
  void comm_loss_reaction(std::uint16_t code, bool emcy, std::vector<CanFrame>& out);
  [[nodiscard]] std::int64_t consumer_time_ns() const;
  void handle_rpdo(const CanFrame& frame);
  void on_sync(std::int64_t now_ns, std::vector<CanFrame>& out);
  void apply_controlword(std::uint16_t cw, std::int64_t now_ns, std::vector<CanFrame>& out);
  void step_dynamics(std::int64_t now_ns, std::vector<CanFrame>& out);
  void enter_fault(std::uint16_t code, std::vector<CanFrame>& out);
  void publish_to_od();
  void boot(std::vector<CanFrame>& out, std::int64_t now_ns);
  [[nodiscard]] std::uint32_t validate_pdo_cob(std::uint16_t comm_index, std::uint32_t value) const;
  [[nodiscard]] std::uint32_t validate_mapping_count(std::uint16_t map_index, bool receive,
                                                     std::uint32_t count) const;
  [[nodiscard]] std::uint32_t validate_mapping_entry(std::uint16_t map_index, bool receive,
                                                     std::uint32_t entry) const;
  [[nodiscard]] bool pdo_valid(std::uint16_t comm_index) const;

  canopen::DriveConfig config_;
  ObjectDictionary od_;
  std::vector<PdoMap> pdos_;
  canopen::NmtState nmt_ = canopen::NmtState::kBootUp;
  canopen::Cia402State state_ = canopen::Cia402State::kNotReadyToSwitchOn;
  std::uint16_t last_controlword_ = 0;
  bool rpdo_pending_ = false;  ///< RPDO data latched, applied at the next SYNC
  std::uint8_t pending_data_[8] = {};
  std::uint16_t pending_map_index_ = 0;
  double position_ = 0.0;  ///< counts
  double velocity_ = 0.0;  ///< counts/s
  std::int32_t target_ = 0;
  bool limit_active_ = false;
  std::int64_t last_step_ns_ = 0;
  std::int64_t next_heartbeat_ns_ = 0;
  bool heartbeat_stopped_ = false;
  bool sdo_silent_ = false;
  std::uint16_t fault_code_ = 0;
  int mode_switch_ms_ = 0;
  std::int64_t mode_due_ns_ = 0;  ///< 0x6061 takes 0x6060's value then; 0 = nothing pending
  bool consumer_armed_ = false;
  bool consumer_lost_ = false;
  std::int64_t consumer_last_ns_ = 0;
  std::int64_t consumer_lost_at_ns_ = 0;
  std::uint32_t consumer_timeouts_ = 0;
};

}  // namespace rhp::hal::virtual_arm
