// rhpd: the robot-side daemon (rhp/app/daemon.h). One cell file configures it:
//
//   rhpd --config config/cell.yaml                  # as the systemd unit runs it
//   rhpd --config cell.yaml --iface loop:test --socket /tmp/rhpd.sock
//
// Exit codes: 0 stopped on request with the arm safe, 2 bad configuration or command line,
// 3 the cell did not come up, 4 the control loop stalled (quick stop), 5 other failure.
#include <sys/signalfd.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <iostream>

#include "rhp/app/daemon.h"
#include "rhp/config/reader.h"

int main(int argc, char** argv) {
  CLI::App app{"rhpd — the rhp robot-side daemon"};
  rhp::app::DaemonOptions options;
  std::string rt_policy;
  app.add_option("--config", options.config_path,
                 "robot cell file (can, drives, arm, daemon, planner)")
      ->required();
  app.add_option("--iface", options.iface,
                 "CAN interface, overrides can.interface (e.g. loop:test)");
  app.add_option("--socket", options.socket_path, "command socket, overrides daemon.socket");
  int task_seed = -1;
  app.add_option("--task-seed", task_seed, "overrides daemon.task_seed")
      ->check(CLI::Range(0, 1 << 30));
  std::string scene_source;
  app.add_option("--scene-source", scene_source, "overrides daemon.scene_source")
      ->check(CLI::IsMember({"simulated", "virtual-cell"}));
  app.add_option("--virtual-cell-socket", options.virtual_cell_socket,
                 "overrides daemon.virtual_cell_socket (the scene service of rhp virtual-cell)");
  std::string observation;
  app.add_option("--observation", observation, "overrides daemon.observation")
      ->check(CLI::IsMember({"camera", "ground-truth"}));
  std::string camera_source;
  app.add_option("--camera-source", camera_source, "overrides daemon.camera_source")
      ->check(CLI::IsMember({"virtual", "socket", "v4l2"}));
  app.add_option("--camera-socket", options.camera_socket,
                 "overrides daemon.camera_socket (the frames of rhp virtual-cell --camera-socket)");
  double replan_budget_ms = -1.0;
  app.add_option("--replan-budget-ms", replan_budget_ms,
                 "overrides executive.replan_budget_ms (the first decision's budget)");
  double ask_ahead_budget_ms = -1.0;
  app.add_option("--ask-ahead-budget-ms", ask_ahead_budget_ms,
                 "overrides executive.ask_ahead_budget_ms (an ask-ahead decision's longest search; "
                 "0: until lead before the executing action ends)");
  double lead_ms = -1.0;
  app.add_option("--lead-ms", lead_ms,
                 "overrides executive.lead_ms (ask-ahead: decisions due this long before the "
                 "executing action ends)");
  app.add_option("--sessions-dir", options.sessions_dir,
                 "record the run as a session under this directory (overrides "
                 "daemon.sessions_dir and daemon.record)");
  app.add_flag("--no-record", options.no_record, "record no session (overrides daemon.record)");
  app.add_flag("--no-dds", options.no_dds, "no DDS participant (overrides daemon.dds)");
  app.add_option("--summary", options.summary_path,
                 "write the final status and control-loop statistics here (JSON) at exit");
  app.add_option("--video", options.video_dir,
                 "one video per task in this directory, roll-outs drawn over the cell");
  app.add_option("--rt-policy", rt_policy, "overrides arm.rt.policy")
      ->check(CLI::IsMember({"enforce", "warn", "off"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : rhp::app::kExitConfig;
  }

  // Signals are handled on the main thread through a signalfd: block them before any thread
  // exists so that every thread inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  if (pthread_sigmask(SIG_BLOCK, &signals, nullptr) != 0) {
    std::cerr << "rhpd: cannot block SIGTERM/SIGINT\n";
    return rhp::app::kExitFault;
  }
  const int signal_fd = signalfd(-1, &signals, SFD_CLOEXEC | SFD_NONBLOCK);
  if (signal_fd < 0) {
    std::cerr << "rhpd: signalfd failed\n";
    return rhp::app::kExitFault;
  }
  try {
    if (!rt_policy.empty()) {
      const rhp::config::Reader root = rhp::config::Reader::load_file(options.config_path);
      rhp::rt::RtSettings rt =
          rhp::rt::read_rt_settings(root.section("arm").optional_section("rt"));
      rt.policy = rt_policy == "enforce" ? rhp::rt::RtPolicy::kEnforce
                  : rt_policy == "off"   ? rhp::rt::RtPolicy::kOff
                                         : rhp::rt::RtPolicy::kWarn;
      options.rt = rt;
    }
    if (task_seed >= 0) options.task_seed = task_seed;
    if (!scene_source.empty())
      options.scene_source = scene_source == "virtual-cell"
                                 ? rhp::app::SceneSourceKind::kVirtualCell
                                 : rhp::app::SceneSourceKind::kSimulated;
    if (!observation.empty())
      options.observation = observation == "camera" ? rhp::app::ObservationKind::kCamera
                                                    : rhp::app::ObservationKind::kGroundTruth;
    if (!camera_source.empty())
      options.camera_source = camera_source == "socket" ? rhp::app::CameraKind::kSocket
                              : camera_source == "v4l2" ? rhp::app::CameraKind::kV4l2
                                                        : rhp::app::CameraKind::kVirtual;
    if (replan_budget_ms != -1.0) options.replan_budget_ms = replan_budget_ms;
    if (lead_ms != -1.0) options.lead_ms = lead_ms;
    if (ask_ahead_budget_ms != -1.0) options.ask_ahead_budget_ms = ask_ahead_budget_ms;
    rhp::app::Daemon daemon(options);
    const int code = daemon.run(signal_fd);
    close(signal_fd);
    return code;
  } catch (const rhp::config::ConfigError& e) {
    std::cerr << "rhpd: " << e.what() << "\n";
    return rhp::app::kExitConfig;
  } catch (const std::invalid_argument& e) {
    std::cerr << "rhpd: " << e.what() << "\n";
    return rhp::app::kExitConfig;
  } catch (const std::exception& e) {
    std::cerr << "rhpd: " << e.what() << "\n";
    return rhp::app::kExitFault;
  }
}
