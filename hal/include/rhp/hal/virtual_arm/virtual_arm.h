#pragma once
// The virtual arm: all drives of a cell (config `drives:`) as CANopen CiA 402 nodes on one bus,
// run by `rhp virtual-arm` as a separate process (or, in tests, on a thread), plus fault
// injection from the command line or a control channel.
//
// Control channel: a Unix datagram socket in the abstract namespace,
// "\0rhp-virtual-arm:<name>". Each datagram is one command; the reply is one datagram, "ok ..."
// or "error: ...". Commands (NODE is a node id or "all"):
//   status                         one line per drive: NMT, 402 state, position, injections
//   stop-heartbeat NODE            stop producing heartbeats     | resume-heartbeat NODE
//   emcy NODE [CODE]               EMCY (default 0x2310 overcurrent) and drive fault
//   drop NODE FRACTION             drop that share (0..1) of the node's outgoing frames
//   delay NODE MS                  delay the node's outgoing frames by MS milliseconds
//   sdo-silent NODE                stop answering SDO requests   | sdo-answer NODE
//   bus-silent                     send nothing at all           | bus-resume
//   bus-off                        put a bus-off error frame on the bus (controller fault)
//   bus-restart                    put a "controller restarted" error frame on the bus
//   error-flood N [bus-off]        N error-passive error frames at once (the last a bus-off)
//   warn NODE [CODE [REGISTER]]    EMCY CODE (default 0x4210) with error register REGISTER
//                                  (default 0x00: a warning), no state change
//   mode-delay NODE MS             0x6061 follows a 0x6060 write MS ms later (default: sim)
//   reboot NODE                    power-cycle the drive (boot-up, unconfigured)
//   clear                          undo every injection (after bus-off: a restarted frame);
//                                  frames still held back by `delay` are discarded: they are
//                                  stale, and a healthy bus must not deliver them late
// Command-line injections use the same commands, scheduled: "<ms after start>:<command>".

#include <atomic>
#include <cstdint>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "rhp/hal/can/bus.h"
#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/virtual_arm/virtual_drive.h"

namespace rhp::hal::virtual_arm {

class VirtualArm {
 public:
  /// `control_name` empty: no control channel. Throws can::CanError if the channel is taken.
  VirtualArm(const canopen::CanCellConfig& config, std::unique_ptr<can::CanBus> bus,
             const std::string& control_name = "");
  ~VirtualArm();
  VirtualArm(const VirtualArm&) = delete;
  VirtualArm& operator=(const VirtualArm&) = delete;

  /// Schedules `command` at `at_ms` after run() starts.
  void schedule(int at_ms, const std::string& command);
  /// Runs until `stop` becomes true: powers the drives on, then serves the bus, the control
  /// channel and the schedule. Blocks in poll() between events (never spins).
  void run(const std::atomic<bool>& stop);
  /// Executes one command (thread-safe with run(); applied by the run() thread before it
  /// replies). Returns the reply text.
  std::string execute(const std::string& command);
  /// Position actual of every drive (counts, in `drives:` order) as the run() thread last
  /// updated it (after every bus event and tick); thread-safe and wait-free, each drive's value
  /// read on its own. Before run(): the initial ones.
  [[nodiscard]] std::vector<double> positions() const;

 private:
  struct Gate {
    double drop = 0.0;
    int delay_ms = 0;
  };
  struct Delayed {
    std::int64_t due_ns;
    CanFrame frame;
  };
  std::string apply(const std::string& command, std::int64_t now_ns);
  void emit(std::vector<CanFrame>& frames, std::int64_t now_ns);
  void serve_control(std::int64_t now_ns);
  [[nodiscard]] std::vector<VirtualDrive*> select(const std::string& node, std::string& error);

  canopen::CanCellConfig config_;
  std::unique_ptr<can::CanBus> bus_;
  std::vector<std::unique_ptr<VirtualDrive>> drives_;
  std::vector<Gate> gates_;
  std::deque<Delayed> delayed_;
  bool bus_silent_ = false;
  bool bus_off_injected_ = false;
  std::mt19937 rng_{12345};
  int control_fd_ = -1;
  std::vector<std::pair<int, std::string>> schedule_;
  std::size_t next_scheduled_ = 0;

  // execute() from other threads: request/response handed to the run() thread.
  std::mutex exec_mutex_;
  std::deque<std::pair<std::string, std::shared_ptr<std::promise<std::string>>>> exec_queue_;
  std::atomic<bool> running_{false};
  /// One atomic per drive, written by the run() thread and read by any: a reader never makes
  /// the drives' thread wait (a mutex here let a preempted normal-priority reader stall the
  /// real-time drives until their bus buffer overflowed). A reader may see joints of two
  /// neighbouring updates (1 ms apart).
  std::unique_ptr<std::atomic<double>[]> positions_;
  std::size_t position_count_ = 0;
  std::mutex apply_mutex_;  ///< serialises apply() when run() is not running
};

/// Sends one command to the control channel `name` and waits up to `timeout_ms` for the reply.
/// Throws can::CanError on timeout or socket failure.
std::string send_control_command(const std::string& name, const std::string& command,
                                 int timeout_ms = 2000);

}  // namespace rhp::hal::virtual_arm
