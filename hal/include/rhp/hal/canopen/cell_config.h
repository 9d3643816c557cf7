#pragma once
// The CAN part of the robot cell description (config/cell.yaml): the `can:` section and the
// `drives:` list. Other sections of the same file (e.g. `arm:`) belong to other modules and are
// neither read nor rejected here; unknown keys *inside* `can:` and inside each drive entry are.
//
//   can:
//     interface: vcan0            # can0 on the robot; "loop:<name>" forces the loopback bus
//     bitrate: 1000000            # bit/s, one of 125000 250000 500000 1000000
//     sync_period_us: 4000        # SYNC (= control) period, 1000..100000 µs
//     heartbeat_producer_ms: 20   # written to each drive's 0x1017
//     heartbeat_timeout_ms: 60    # master's consumer timeout, >= 1.5 x producer time
//     pdo_timeout_cycles: 3       # TPDO missing for this many SYNC periods -> fault
//     sdo_timeout_ms: 100         # per expedited transfer
//     boot_timeout_ms: 2000       # NMT reset -> boot-up heartbeat
//     mode_switch_timeout_ms: 500 # 0x6060 written -> 0x6061 must show it within this time
//     master_node_id: 127         # the master's own node id (its heartbeat is 0x700 + id)
//     master_heartbeat_ms: 20     # the master's heartbeat period (sent from cycle())
//     master_heartbeat_timeout_ms: 100  # written to each drive's consumer entry 0x1016:01
//     comm_loss_reaction: quick-stop    # 0x6007 on every drive: quick-stop (3) | fault (1)
//     quick_stop_option_code: 6   # 0x605A on every drive: 6 ramp and hold | 2 ramp, disable
//   drives:
//     - name: shoulder
//       node_id: 1
//       sim: {...}                # optional; only `rhp virtual-arm` reads it (DriveSimConfig)

#include <cstdint>
#include <string>
#include <vector>

#include "rhp/config/reader.h"

namespace rhp::hal::canopen {

/// How the virtual arm emulates one joint, in raw encoder counts (defaults when `sim:` absent).
struct DriveSimConfig {
  std::int32_t min_counts = -1'000'000;
  std::int32_t max_counts = 1'000'000;
  double max_velocity_cps = 500'000.0;            ///< counts/s
  double max_accel_cps2 = 5'000'000.0;            ///< counts/s², also the quick-stop deceleration
  double lag_s = 0.01;                            ///< first-order tracking time constant
  std::int32_t following_error_counts = 200'000;  ///< |target - actual| above this -> drive fault
  std::int32_t initial_counts = 0;
  int mode_switch_ms = 12;  ///< 0x6060 written -> 0x6061 shows the new mode this much later
};

struct DriveConfig {
  std::string name;
  std::uint8_t node_id = 0;
  DriveSimConfig sim;
};

struct CanCellConfig {
  std::string interface = "vcan0";
  int bitrate = 1'000'000;
  int sync_period_us = 4000;
  int heartbeat_producer_ms = 20;
  int heartbeat_timeout_ms = 60;
  int pdo_timeout_cycles = 3;
  int sdo_timeout_ms = 100;
  int boot_timeout_ms = 2000;
  int mode_switch_timeout_ms = 500;
  /// The master is a CANopen node too: it produces a heartbeat (0x700 + master_node_id, state
  /// operational) every master_heartbeat_ms from cycle(), and configures every drive to consume
  /// it (0x1016:01 = node id << 16 | master_heartbeat_timeout_ms) and to react to its loss with
  /// comm_loss_reaction (0x6007). A dead daemon, or a stalled control loop, stops the arm.
  std::uint8_t master_node_id = 127;
  int master_heartbeat_ms = 20;
  int master_heartbeat_timeout_ms = 100;
  std::int16_t comm_loss_reaction = 3;      ///< 0x6007 abort connection option code
  std::int16_t quick_stop_option_code = 6;  ///< 0x605A quick stop option code
  std::vector<DriveConfig> drives;

  [[nodiscard]] std::int64_t sync_period_ns() const { return std::int64_t{sync_period_us} * 1000; }
  /// The smallest master_heartbeat_timeout_ms that works with `sync_period_us`: the heartbeat is
  /// sent from cycle(), so its interval varies by up to one SYNC period (`sync_us`).
  [[nodiscard]] int min_master_heartbeat_timeout_ms(int sync_us) const;
  /// Index of the drive with that node id, or -1.
  [[nodiscard]] int drive_index(std::uint8_t node_id) const;
};

/// Reads `can:` and `drives:` from a cell description. Throws config::ConfigError naming file,
/// line, key, value and allowed range.
[[nodiscard]] CanCellConfig read_can_config(const config::Reader& root);
[[nodiscard]] CanCellConfig load_can_config(const std::string& path);

}  // namespace rhp::hal::canopen
