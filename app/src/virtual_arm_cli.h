#pragma once
// The command line of the virtual arm: the arm's drives as CANopen CiA 402 nodes on a CAN
// interface (the test double of the real arm; rhp/hal/virtual_arm/virtual_arm.h lists the
// control commands). Two programs carry it: `rhp virtual-arm` and `rhp-virtual-arm`, a
// standalone program that links only the drive side (no planner, no libtorch) and so starts in
// milliseconds, for bus benches and for tests that start many drives (under emulation, loading
// libtorch's operator registry costs seconds per start).
//
//   rhp virtual-arm --iface vcan0 --config config/cell.yaml --control arm1
//   rhp-virtual-arm --iface loop:test --inject "2000:stop-heartbeat 2" --seconds 10
//   rhp virtual-arm --control arm1 --send "emcy 3 0x2310"
//   rhp-virtual-arm --iface loop:bench --fifo-priority 70    # SCHED_FIFO if permitted

#include <CLI/CLI.hpp>
#include <functional>

namespace rhp::app {

/// Adds the virtual arm's options to `app` and a callback that runs it and passes its exit code
/// (0 ok, 1 a --send command refused, 2 bad arguments) to `on_exit`.
void add_virtual_arm_options(CLI::App& app, std::function<void(int)> on_exit);

}  // namespace rhp::app
