#pragma once
// The daemon's view of the robot cell file (config/cell.yaml): `daemon:` (control socket,
// logging, stop and stall limits, where the scene comes from), what decides from `planner:`
// (heuristic, action space, roll-outs), and the `executive:` timing and `planner:` thread
// placement as rt reads them (rt/executive_config.h). The CAN, drive and arm sections of the same
// file are read by hal (cell_config.h, arm_config.h); one file describes one cell.
//
// Every key is optional (the defaults are the shipped cell's) and range-checked at load time:
// a bad value throws config::ConfigError naming the file, line, key, value and allowed range;
// an unknown key (a typo) is refused the same way, also at the file's top level.

#include <cstdint>
#include <string>

#include "rhp/config/reader.h"
#include "rhp/rt/executive_config.h"

namespace rhp::app {

enum class DaemonLogLevel : std::uint8_t { kDebug, kInfo, kWarn, kError };
[[nodiscard]] const char* to_string(DaemonLogLevel level);

/// Where observed scenes come from (rhp/app/cell_scene_source.h): kSimulated, a virtual cell
/// inside rhpd whose world follows the joints the master measures; kVirtualCell, the scene
/// service of a separate `rhp virtual-cell` process. Both lay out a new task per `start` in a
/// world perturbed from the planner's model. Camera perception joins behind the same choice.
enum class SceneSourceKind : std::uint8_t { kSimulated, kVirtualCell };

/// How the objects' poses are observed (rhp/app/perceived_scene_source.h): kCamera, marker
/// perception on camera frames; kGroundTruth, the cell's own observer of its world (poses with
/// the execution model's noise), for tests and comparisons that say so.
enum class ObservationKind : std::uint8_t { kCamera, kGroundTruth };
[[nodiscard]] const char* to_string(ObservationKind kind);

/// The camera perception reads: kVirtual renders the simulated cell inside rhpd; kSocket reads
/// the frames `rhp virtual-cell --camera-socket` serves; kV4l2 a V4L2 device.
enum class CameraKind : std::uint8_t { kVirtual, kSocket, kV4l2 };
[[nodiscard]] const char* to_string(CameraKind kind);

struct DaemonConfig {
  /// Unix stream socket of the command interface (`rhp cell`, `rhp status`).
  std::string socket_path = "/run/rhpd/control.sock";
  DaemonLogLevel log_level = DaemonLogLevel::kInfo;
  /// First SIGTERM: the running action may finish, then the drives are disabled; after this
  /// long the daemon quick-stops instead (s).
  double safe_stop_timeout_s = 10.0;
  /// The control loop counts as stalled when no new cycle was seen for this long (ms): the
  /// daemon quick-stops, stops feeding the systemd watchdog and exits with kExitStalled.
  double loop_stall_ms = 500.0;
  SceneSourceKind scene_source = SceneSourceKind::kSimulated;
  /// The scene socket of `rhp virtual-cell` (scene_source virtual-cell).
  std::string virtual_cell_socket = "/run/rhpd/virtual-cell.sock";
  ObservationKind observation = ObservationKind::kCamera;
  CameraKind camera_source = CameraKind::kVirtual;
  std::string camera_socket = "/run/rhpd/camera.sock";  ///< camera_source socket
  std::string camera_device = "/dev/video0";            ///< camera_source v4l2
  /// The camera and perception file (config/camera.yaml's schema); a relative path is looked
  /// for beside the cell file, then in the shipped configuration directory.
  std::string camera_file = "camera.yaml";
  /// `rhp calibrate`'s output; empty: calibrate at start from the empty table.
  std::string calibration_file;
  /// The simulated cell's task seed: task k of a daemon run is TaskGenerator(seed, k) (the
  /// virtual cell process has its own, --task-seed).
  std::uint64_t task_seed = 1;
  /// Accept the command interface's `inject` requests (a held planner, a stalled control
  /// loop): for tests of the runtime, never on a production cell.
  bool allow_fault_injection = false;
  /// Joint speed for homing before the first task, as a share of the joint limits.
  double home_speed_fraction = 0.5;
  /// Record each daemon run as a session (rhp/app/daemon_recording.h) under sessions_dir.
  bool record = true;
  std::string sessions_dir = "/var/lib/rhpd/sessions";
  /// Publish the cell on DDS and take its commands (rhp/app/daemon_dds.h; the `dds:` section).
  bool dds = true;
};

/// What decides (the `planner:` keys rt does not read; rt checks the section's key set).
struct DaemonPlannerConfig {
  std::string heuristic = "scripted";       ///< "scripted" or a model file
  std::string action_space = "continuous";  ///< "continuous" or "discrete"
  int rollouts = 8;                         ///< N
  int horizon = 4;                          ///< H
};

struct DaemonSettings {
  DaemonConfig daemon;
  DaemonPlannerConfig planner;
  /// Decision timing (executive.lead_ms, replan_budget_ms, min_budget_ms) and the planner's
  /// threads and CPUs (planner.threads, cpus).
  rt::ExecutiveSettings executive;
};

/// Reads `daemon:`, `planner:` and `executive:` from the cell file at `path`, and refuses
/// top-level keys that no module reads. Throws config::ConfigError.
[[nodiscard]] DaemonSettings load_daemon_settings(const std::string& path);
/// The same from an already loaded root (for tests of one section).
[[nodiscard]] DaemonSettings read_daemon_settings(const config::Reader& root);

/// Exit codes of rhpd.
inline constexpr int kExitOk = 0;           ///< stopped on request (SIGTERM/SIGINT), arm safe
inline constexpr int kExitConfig = 2;       ///< bad configuration or command line
inline constexpr int kExitStartFailed = 3;  ///< the cell did not come up (bus, drives)
inline constexpr int kExitStalled = 4;      ///< the control loop stalled: quick stop, then exit
inline constexpr int kExitFault = 5;        ///< an unrecoverable error while running

}  // namespace rhp::app
