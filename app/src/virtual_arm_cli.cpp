// The virtual arm's command line, shared by `rhp virtual-arm` and the standalone
// `rhp-virtual-arm` (see virtual_arm_cli.h).
#include "virtual_arm_cli.h"

#include <sched.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <iostream>
#include <memory>
#include <thread>

#include "rhp/config/reader.h"
#include "rhp/hal/can/bus.h"
#include "rhp/hal/canopen/cell_config.h"
#include "rhp/hal/virtual_arm/virtual_arm.h"

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int /*signal*/) {
  g_stop.store(true);
}

struct Options {
  std::string iface;
  std::string config;
  std::string control;
  std::vector<std::string> inject;
  std::string send;
  double seconds = 0.0;
  int fifo_priority = 0;
};

/// Runs this process at SCHED_FIFO `priority` if permitted; says which way it went.
void set_realtime(int priority) {
  if (priority <= 0) return;
  sched_param sp{};
  sp.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
    std::cerr << "rhp.virtual-arm: running at SCHED_FIFO " << priority << "\n";
  } else {
    const int err = errno;
    std::cerr << "rhp.virtual-arm: SCHED_FIFO " << priority << " not permitted ("
              << std::strerror(err) << "): running at normal priority\n";
  }
}

int run_virtual_arm(const Options& o) {
  using namespace rhp::hal;
  if (!o.send.empty()) {
    if (o.control.empty()) {
      std::cerr << "rhp virtual-arm: --send needs --control NAME\n";
      return 2;
    }
    const std::string reply = virtual_arm::send_control_command(o.control, o.send);
    std::cout << reply << "\n";
    return reply.rfind("ok", 0) == 0 ? 0 : 1;
  }
  set_realtime(o.fifo_priority);
  canopen::CanCellConfig config = canopen::load_can_config(o.config);
  if (!o.iface.empty()) config.interface = o.iface;
  auto bus = can::open_bus(config.interface, can::BusSelection::kAuto,
                           [](const std::string& line) { std::cerr << line << "\n"; });
  virtual_arm::VirtualArm arm(config, std::move(bus), o.control);
  for (const std::string& spec : o.inject) {
    const auto colon = spec.find(':');
    if (colon == std::string::npos) {
      std::cerr << "rhp virtual-arm: --inject '" << spec << "' is not '<ms>:<command>'\n";
      return 2;
    }
    arm.schedule(std::stoi(spec.substr(0, colon)), spec.substr(colon + 1));
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::cerr
      << "rhp.virtual-arm: " << config.drives.size() << " drives on "
      << config.interface << (o.control.empty() ? "" : ", control channel '" + o.control + "'")
      << "\n";
  if (o.seconds > 0) {
    std::thread timer([&] {
      const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.seconds);
      while (!g_stop.load() && std::chrono::steady_clock::now() < end)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      g_stop.store(true);
    });
    arm.run(g_stop);
    timer.join();
  } else {
    arm.run(g_stop);
  }
  std::cerr << "rhp.virtual-arm: stopped\n";
  return 0;
}

}  // namespace

namespace rhp::app {

void add_virtual_arm_options(CLI::App& sub, std::function<void(int)> on_exit) {
  auto opts = std::make_shared<Options>();
  opts->config = rhp::config::default_config_dir() + "/cell.yaml";
  sub.add_option("--iface", opts->iface,
                 "CAN interface (overrides can.interface); loop:<name> = loopback bus");
  sub.add_option("--config", opts->config, "cell description (can: and drives: sections)");
  sub.add_option("--control", opts->control, "name of the fault-injection control channel");
  sub.add_option("--inject", opts->inject,
                 "scheduled fault injection '<ms>:<command>' (repeatable)");
  sub.add_option("--send", opts->send,
                 "client mode: send one command to the --control channel and print the reply");
  sub.add_option("--seconds", opts->seconds, "run for this long (default: until SIGINT/SIGTERM)");
  sub.add_option("--fifo-priority", opts->fifo_priority,
                 "run the drives at SCHED_FIFO with this priority (1..99) if permitted")
      ->check(CLI::Range(0, 99));
  sub.callback([opts, on_exit] { on_exit(run_virtual_arm(*opts)); });
}

}  // namespace rhp::app
