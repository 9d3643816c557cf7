#include "rhp/app/daemon_config.h"

#include <limits>

namespace rhp::app {

const char* to_string(DaemonLogLevel level) {
  switch (level) {
    case DaemonLogLevel::kDebug:
      return "debug";
    case DaemonLogLevel::kInfo:
      return "info";
    case DaemonLogLevel::kWarn:
      return "warn";
    case DaemonLogLevel::kError:
      return "error";
  }
  return "?";
}

DaemonSettings read_daemon_settings(const config::Reader& root) {
  // The cell file's sections and who reads them; anything else is a typo.
  root.reject_unknown_keys(
      {"can", "drives", "gripper", "arm", "daemon", "executive", "planner", "dds"});
  DaemonSettings s;
  const config::Reader d = root.optional_section("daemon");
  d.reject_unknown_keys({"socket", "log_level", "safe_stop_timeout_s", "loop_stall_ms",
                         "scene_source", "virtual_cell_socket", "task_seed", "home_speed_fraction",
                         "allow_fault_injection", "record", "sessions_dir", "dds"});
  s.daemon.socket_path = d.text("socket", s.daemon.socket_path);
  if (s.daemon.socket_path.empty() || s.daemon.socket_path.size() > 100) {
    throw d.error("socket", "'" + s.daemon.socket_path +
                                "' is not a usable Unix socket path (1..100 characters)");
  }
  const std::string level = d.choice("log_level", "info", {"debug", "info", "warn", "error"});
  s.daemon.log_level = level == "debug"   ? DaemonLogLevel::kDebug
                       : level == "warn"  ? DaemonLogLevel::kWarn
                       : level == "error" ? DaemonLogLevel::kError
                                          : DaemonLogLevel::kInfo;
  s.daemon.safe_stop_timeout_s =
      d.number("safe_stop_timeout_s", s.daemon.safe_stop_timeout_s, 0.1, 120.0);
  s.daemon.loop_stall_ms = d.number("loop_stall_ms", s.daemon.loop_stall_ms, 10.0, 10000.0);
  s.daemon.scene_source =
      d.choice("scene_source", "simulated", {"simulated", "virtual-cell"}) == "virtual-cell"
          ? SceneSourceKind::kVirtualCell
          : SceneSourceKind::kSimulated;
  s.daemon.virtual_cell_socket = d.text("virtual_cell_socket", s.daemon.virtual_cell_socket);
  if (s.daemon.virtual_cell_socket.empty() || s.daemon.virtual_cell_socket.size() > 100) {
    throw d.error("virtual_cell_socket",
                  "'" + s.daemon.virtual_cell_socket +
                      "' is not a usable Unix socket path (1..100 characters)");
  }
  s.daemon.allow_fault_injection = d.boolean("allow_fault_injection", false);
  s.daemon.task_seed =
      static_cast<std::uint64_t>(d.integer("task_seed", 1, 0, std::numeric_limits<int>::max()));
  s.daemon.home_speed_fraction =
      d.number("home_speed_fraction", s.daemon.home_speed_fraction, 0.05, 1.0);
  s.daemon.record = d.boolean("record", s.daemon.record);
  s.daemon.dds = d.boolean("dds", s.daemon.dds);
  s.daemon.sessions_dir = d.text("sessions_dir", s.daemon.sessions_dir);
  if (s.daemon.sessions_dir.empty())
    throw d.error("sessions_dir", "'' is not a directory path (a non-empty path)");

  const config::Reader p = root.section("planner");
  s.planner.heuristic = p.text("heuristic", s.planner.heuristic);
  s.planner.action_space = p.choice("action_space", "continuous", {"continuous", "discrete"});
  s.planner.rollouts = p.integer("rollouts", s.planner.rollouts, 1, 4096);
  s.planner.horizon = p.integer("horizon", s.planner.horizon, 1, 64);
  s.executive = rt::read_executive_settings(root);  // also refuses unknown planner: keys
  return s;
}

DaemonSettings load_daemon_settings(const std::string& path) {
  return read_daemon_settings(config::Reader::load_file(path));
}

}  // namespace rhp::app
