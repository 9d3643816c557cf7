// `rhp arm`: bring-up tool for the arm's drives, run by hand on the day the arm is connected.
//
//   rhp arm --iface can0 --config config/cell.yaml status
//   rhp arm --iface can0 enable [--hold 10]      # enable, print, hold enabled for 10 s, disable
//   rhp arm --iface can0 home
//   rhp arm --iface can0 move 0.1 0.05 0.3 --jaw closed
//   rhp arm --iface can0 fault-reset
//
// Every invocation starts the control loop, configures the drives over SDO (NMT reset
// communication, PDO mapping, heartbeat, CSP mode) and prints drive states and positions. Motion
// commands enable the drives, move, and disable them again before exiting; Ctrl-C stops any
// motion with a quick stop. Exit code 0 on success, 1 on a refused/failed action, 2 on bad input.
#include <atomic>
#include <csignal>
#include <iostream>
#include <memory>
#include <thread>

#include "rhp/app/arm_session.h"
#include "rhp/app/command.h"
#include "rhp/config/reader.h"
#include "rhp/hal/arm/trajectory.h"

namespace {

std::atomic<bool> g_cancel{false};
extern "C" void on_arm_signal(int /*signal*/) {
  g_cancel.store(true);
}

struct ArmOptions {
  std::string iface;
  std::string config;
  std::string can_log;
  double rate_hz = 0.0;
  double hold_s = 0.0;
  std::string action;
  std::vector<double> pose;
  std::string jaw;
};

int run_arm(const ArmOptions& o) {
  using namespace rhp;
  struct sigaction sa {};
  sa.sa_handler = on_arm_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  app::ArmSessionOptions so;
  so.config_path = o.config;
  so.iface = o.iface;
  so.can_log_path = o.can_log;
  if (o.rate_hz > 0) {
    so.rate_hz = o.rate_hz;
  }
  so.cancel = &g_cancel;
  so.log = [](const std::string& line) { std::cerr << "rhp.arm: " << line << "\n"; };
  app::ArmSession session(so);
  std::cerr << "rhp.arm: " << session.bus_load().message << "\n";
  session.start();
  int rc = 0;
  try {
    if (o.action == "status") {
      // nothing beyond the status print below
    } else if (o.action == "enable") {
      session.enable();
      std::cout << session.describe(session.snapshot()) << "\n";
      const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.hold_s);
      while (!g_cancel.load() && std::chrono::steady_clock::now() < end) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      session.disable();
    } else if (o.action == "disable") {
      session.disable();
    } else if (o.action == "fault-reset") {
      session.fault_reset();
    } else if (o.action == "home") {
      session.enable();
      session.home();
      session.disable();
    } else if (o.action == "move") {
      scene::CellAction action;
      action.target = {o.pose[0], o.pose[1], o.pose[2]};
      action.jaw = o.jaw == "open"     ? scene::JawCommand::kOpen
                   : o.jaw == "closed" ? scene::JawCommand::kClose
                                       : scene::JawCommand::kKeep;
      session.enable();
      try {
        session.move(action);
      } catch (...) {
        try {
          session.disable();
        } catch (const app::ArmSessionError& e) {
          std::cerr << "rhp.arm: " << e.what() << "\n";
        }
        throw;
      }
      session.disable();
    }
  } catch (const hal::arm::MotionRefused& e) {
    std::cerr << "rhp.arm: " << o.action << " refused before motion: " << e.what() << "\n";
    rc = 1;
  } catch (const app::ArmSessionError& e) {
    std::cerr << "rhp.arm: " << o.action << " failed: " << e.what() << "\n";
    rc = 1;
  }
  std::cout << session.describe(session.snapshot()) << "\n";
  const rt::LoopStats& stats = session.stop();
  std::cerr << "rhp.arm: " << stats.cycles << " cycles at " << session.rate_hz() << " Hz, "
            << stats.overruns << " overruns (" << stats.periods_skipped
            << " periods skipped), wake-up p99 "
            << static_cast<double>(stats.wake_latency.quantile_ns(0.99)) / 1000.0 << " us\n";
  return rc;
}

void setup_arm(CLI::App& sub) {
  auto o = std::make_shared<ArmOptions>();
  o->config = rhp::config::default_config_dir() + "/cell.yaml";
  sub.add_option("--iface", o->iface,
                 "CAN interface (overrides can.interface); loop:<name> = loopback bus");
  sub.add_option("--config", o->config, "cell description (can:, drives:, arm:)")
      ->check(CLI::ExistingFile);
  sub.add_option("--rate", o->rate_hz, "control rate in Hz (overrides arm.control.rate_hz)");
  sub.add_option("--can-log", o->can_log, "write every CAN frame to this can-utils log");
  sub.require_subcommand(1);
  sub.add_subcommand("status", "configure the drives and print their states and positions")
      ->callback([o] { o->action = "status"; });
  auto* enable = sub.add_subcommand("enable", "enable all drives, print, hold, then disable");
  enable->add_option("--hold", o->hold_s, "seconds to hold the drives enabled (Ctrl-C ends)");
  enable->callback([o] { o->action = "enable"; });
  sub.add_subcommand("disable", "bring all drives to switch-on-disabled")->callback([o] {
    o->action = "disable";
  });
  sub.add_subcommand("home", "enable, joint move to the configured home, disable")->callback([o] {
    o->action = "home";
  });
  sub.add_subcommand("fault-reset", "clear a latched fault")->callback([o] {
    o->action = "fault-reset";
  });
  auto* move =
      sub.add_subcommand("move", "straight-line move of the tool to X Y (m) YAW (rad), cell frame");
  move->add_option("pose", o->pose, "X Y YAW")->expected(3)->required();
  move->add_option("--jaw", o->jaw, "jaw command after the move")
      ->check(CLI::IsMember({"open", "closed"}));
  move->callback([o] { o->action = "move"; });
  sub.final_callback([o] {
    try {
      rhp::app::set_exit_code(run_arm(*o));
    } catch (const std::exception& e) {
      std::cerr << "rhp.arm: error: " << e.what() << "\n";
      rhp::app::set_exit_code(1);
    }
  });
}

const bool kRegistered = rhp::app::register_command(
    {"arm", "Bring-up of the arm's drives: status|enable|disable|home|move X Y YAW|fault-reset",
     &setup_arm});

}  // namespace
