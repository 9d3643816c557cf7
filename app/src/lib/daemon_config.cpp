#include "rhp/app/daemon_config.h"

#include <limits>

#include "rhp/heuristic/default_models.h"
#include "rhp/sim/action.h"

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

const char* to_string(ObservationKind kind) {
  return kind == ObservationKind::kCamera ? "camera" : "ground-truth";
}

const char* to_string(CameraKind kind) {
  switch (kind) {
    case CameraKind::kVirtual:
      return "virtual";
    case CameraKind::kSocket:
      return "socket";
    case CameraKind::kV4l2:
      return "v4l2";
  }
  return "?";
}

namespace {

void check_socket_path(const config::Reader& d, const char* key, const std::string& path) {
  if (path.empty() || path.size() > 100)
    throw d.error(key, "'" + path + "' is not a usable Unix socket path (1..100 characters)");
}

}  // namespace

DaemonSettings read_daemon_settings(const config::Reader& root) {
  // The cell file's sections and who reads them; anything else is a typo.
  root.reject_unknown_keys(
      {"can", "drives", "gripper", "arm", "daemon", "executive", "planner", "dds"});
  DaemonSettings s;
  const config::Reader d = root.optional_section("daemon");
  d.reject_unknown_keys({"socket", "log_level", "safe_stop_timeout_s", "loop_stall_ms",
                         "scene_source", "virtual_cell_socket", "task_seed", "home_speed_fraction",
                         "allow_fault_injection", "record", "sessions_dir", "dds", "observation",
                         "camera_source", "camera_socket", "camera_device", "camera_file",
                         "calibration_file"});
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
  s.daemon.observation = d.choice("observation", "camera", {"camera", "ground-truth"}) == "camera"
                             ? ObservationKind::kCamera
                             : ObservationKind::kGroundTruth;
  const std::string camera = d.choice("camera_source", "virtual", {"virtual", "socket", "v4l2"});
  s.daemon.camera_source = camera == "socket" ? CameraKind::kSocket
                           : camera == "v4l2" ? CameraKind::kV4l2
                                              : CameraKind::kVirtual;
  s.daemon.camera_socket = d.text("camera_socket", s.daemon.camera_socket);
  check_socket_path(d, "camera_socket", s.daemon.camera_socket);
  s.daemon.camera_device = d.text("camera_device", s.daemon.camera_device);
  if (s.daemon.camera_device.empty())
    throw d.error("camera_device", "'' is not a device path (e.g. /dev/video0)");
  s.daemon.camera_file = d.text("camera_file", s.daemon.camera_file);
  if (s.daemon.camera_file.empty())
    throw d.error("camera_file", "'' is not a file path (e.g. camera.yaml)");
  s.daemon.calibration_file = d.text("calibration_file", s.daemon.calibration_file);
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
  // "default": the shipped model of the action space, named by its path from here on (the
  // recorded model hash and replays see the file that decided).
  s.planner.heuristic = heuristic::resolve_model_choice(
      s.planner.heuristic, sim::parse_action_space_kind(s.planner.action_space));
  s.planner.rollouts = p.integer("rollouts", s.planner.rollouts, 1, 4096);
  s.planner.horizon = p.integer("horizon", s.planner.horizon, 1, 64);
  s.executive = rt::read_executive_settings(root);  // also refuses unknown planner: keys
  return s;
}

DaemonSettings load_daemon_settings(const std::string& path) {
  return read_daemon_settings(config::Reader::load_file(path));
}

}  // namespace rhp::app
