#include "rhp/hal/canopen/bus_load.h"

#include <cstdio>

namespace rhp::hal::canopen {

int can_frame_bits_worst_case(int dlc) {
  if (dlc < 0 || dlc > 8) {
    throw std::invalid_argument("CAN data length " + std::to_string(dlc) + " outside [0, 8]");
  }
  const int stuffable = 34 + 8 * dlc;
  const int stuff_bits = (stuffable - 1) / 4;
  constexpr int kTailBits = 10;
  constexpr int kIntermissionBits = 3;
  return stuffable + stuff_bits + kTailBits + kIntermissionBits;
}

BusLoadInput master_bus_load_input(double bitrate_bps, double rate_hz, int drives,
                                   double heartbeat_period_ms, double max_share) {
  BusLoadInput in;
  in.bitrate_bps = bitrate_bps;
  in.rate_hz = rate_hz;
  in.drives = drives;
  in.rpdo_dlcs = {6};
  in.tpdo_dlcs = {6, 4};
  in.heartbeat_period_ms = heartbeat_period_ms;
  in.max_share = max_share;
  return in;
}

BusLoad compute_bus_load(const BusLoadInput& input) {
  if (!(input.bitrate_bps > 0.0) || !(input.rate_hz > 0.0)) {
    throw std::invalid_argument("bus load: bitrate and control rate must be positive");
  }
  if (input.drives < 0 || input.heartbeat_period_ms < 0.0) {
    throw std::invalid_argument("bus load: negative drive count or heartbeat period");
  }
  BusLoad load;
  load.sync_bits = can_frame_bits_worst_case(input.sync_dlc);
  std::string frames;
  for (const auto* list : {&input.rpdo_dlcs, &input.tpdo_dlcs}) {
    const char* kind = list == &input.rpdo_dlcs ? "RPDO" : "TPDO";
    for (int dlc : *list) {
      const int bits = can_frame_bits_worst_case(dlc);
      load.drive_bits += bits;
      frames += (frames.empty() ? "" : " + ") + std::string(kind) + " " + std::to_string(bits);
    }
  }
  if (input.heartbeat_period_ms > 0.0) {
    const double cycles_per_heartbeat = input.heartbeat_period_ms * 1e-3 * input.rate_hz;
    load.heartbeat_bits = input.drives * can_frame_bits_worst_case(1) / cycles_per_heartbeat;
  }
  load.bits_per_cycle =
      load.sync_bits + static_cast<double>(input.drives) * load.drive_bits + load.heartbeat_bits;
  load.wire_us_per_cycle = load.bits_per_cycle * 1e6 / input.bitrate_bps;
  load.period_us = 1e6 / input.rate_hz;
  load.share = load.wire_us_per_cycle / load.period_us;
  load.ok = load.share <= input.max_share;
  char heartbeat[64] = "";
  if (load.heartbeat_bits > 0.0) {
    std::snprintf(heartbeat, sizeof(heartbeat), " + heartbeats %.1f bit", load.heartbeat_bits);
  }
  char text[400];
  std::snprintf(text, sizeof(text),
                "bus load %.1f%% of %.0f kbit/s at %.0f Hz: SYNC %d bit + %d drives x (%s bit)%s = "
                "%.0f bit = %.1f us per %.1f us cycle (limit %.0f%%)",
                load.share * 100.0, input.bitrate_bps / 1000.0, input.rate_hz, load.sync_bits,
                input.drives, frames.c_str(), heartbeat, load.bits_per_cycle,
                load.wire_us_per_cycle, load.period_us, input.max_share * 100.0);
  load.message = text;
  return load;
}

BusLoad check_bus_load(const BusLoadInput& input) {
  BusLoad load = compute_bus_load(input);
  if (!load.ok) {
    throw BusLoadError("refused: " + load.message);
  }
  return load;
}

}  // namespace rhp::hal::canopen
