#pragma once
// CAN bus budget of the control cycle: every cycle carries one SYNC plus the
// RPDOs and TPDOs of every drive (the contract's minimum is one of each; this project's master
// sends TPDO1 and TPDO2, see hal/canopen/codec.h), and each drive's heartbeat adds its share.
// A configuration whose worst-case wire time per cycle exceeds a share of the period (default
// 60%) is refused before anything is sent.
//
// Worst case per classic standard (11-bit) data frame with `dlc` data bytes:
//   stuffable part SOF..CRC = 1+11+1+1+1+4 + 8*dlc + 15 = 34 + 8*dlc bits,
//   at most floor((34 + 8*dlc - 1) / 4) stuff bits,
//   fixed tail CRC delimiter + ACK slot + ACK delimiter + EOF = 10 bits, intermission 3 bits.
// 8 data bytes: 135 bits = 135 us at 1 Mbit/s; SYNC (dlc 0): 55 bits.

#include <stdexcept>
#include <string>
#include <vector>

namespace rhp::hal::canopen {

/// Worst-case bits on the wire of one standard data frame with `dlc` bytes (0..8), including
/// bit stuffing and the 3-bit intermission. Throws std::invalid_argument outside 0..8.
[[nodiscard]] int can_frame_bits_worst_case(int dlc);

struct BusLoadInput {
  double bitrate_bps = 1e6;
  double rate_hz = 250.0;
  int drives = 5;
  int sync_dlc = 0;               ///< SYNC without counter
  std::vector<int> rpdo_dlcs{8};  ///< per drive and cycle, master -> drive
  std::vector<int> tpdo_dlcs{8};  ///< per drive and cycle, drive -> master
  double max_share = 0.6;
  double heartbeat_period_ms = 0.0;  ///< each drive's 1-byte heartbeat; 0 = not counted
};

/// The traffic of this project's CANopen master (hal/canopen/codec.h): RPDO1 6 bytes, TPDO1
/// 6 bytes, TPDO2 4 bytes per drive, plus heartbeats.
[[nodiscard]] BusLoadInput master_bus_load_input(double bitrate_bps, double rate_hz, int drives,
                                                 double heartbeat_period_ms, double max_share);

struct BusLoad {
  int sync_bits = 0;
  int drive_bits = 0;           ///< all PDOs of one drive per cycle
  double heartbeat_bits = 0.0;  ///< all drives' heartbeats, averaged per cycle
  double bits_per_cycle = 0.0;
  double wire_us_per_cycle = 0.0;
  double period_us = 0.0;
  double share = 0.0;  ///< wire time / period
  bool ok = false;
  /// e.g. "bus load 35.1% of 1000 kbit/s at 250 Hz: SYNC 55 bit + 5 drives x (RPDO 135 + TPDO 135
  /// bit) = 1405 bit = 1405.0 us per 4000.0 us cycle (limit 60%)"
  std::string message;
};

class BusLoadError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Computes the worst-case load. Throws std::invalid_argument on non-positive bitrate or rate,
/// negative drive count, or dlc outside 0..8.
[[nodiscard]] BusLoad compute_bus_load(const BusLoadInput& input);
/// compute_bus_load, then throws BusLoadError("refused: " + message) when over the limit.
BusLoad check_bus_load(const BusLoadInput& input);

}  // namespace rhp::hal::canopen
