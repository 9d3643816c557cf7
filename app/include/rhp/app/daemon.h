#pragma once
// rhpd, the robot-side daemon: one robot cell (config/cell.yaml), its arm over CAN, the anytime
// planner thread, a scene source, and the command interface.
//
// Threads:
//  - main thread (run()): signals (through a signalfd the caller blocked them for), the control
//    socket, systemd readiness and watchdog, and the health check of the control loop. It never
//    touches the arm directly: it posts requests to the cell thread and reads its published
//    status.
//  - cell thread: the ArmSession's operator (brings the cell up, enables, homes, moves) and the
//    task runner: per task it has the scene source lay out the scene, moves the tool to the
//    task's start, then steps the executive (rt/executive.h) until it judges the task: the
//    executive asks the planner (PlannerDecisionSource) for decisions from the observed or the
//    predicted scene and hands trajectories to the control thread.
//  - the control loop's real-time thread and the CANopen master's threads (ArmSession), and the
//    planner thread with its roll-out workers (sim/planner_thread.h).
//
// Stops: the first SIGTERM/SIGINT lets a running motion end (at most
// daemon.safe_stop_timeout_s), disables the drives and exits kExitOk; a second one, or a stalled
// control loop (no new cycle for daemon.loop_stall_ms; the systemd keep-alive stops too),
// quick-stops at once. SIGKILL leaves the drives to their own supervision of the master's
// heartbeat (hal/canopen/master.h): they quick-stop within can.master_heartbeat_timeout_ms.
//
// Scene source (daemon.scene_source, rhp/app/cell_scene_source.h): a virtual cell whose world
// follows the arm's joints, in-process ("simulated") or the `rhp virtual-cell` process
// ("virtual-cell"). The planner sees only its noisy observations plus the catalogue's priors;
// tasks are counted by the executed world's judgement where the source has one.
// Observation (daemon.observation, rhp/app/perceived_scene_source.h): by default the objects'
// poses come from marker perception on the camera's frames; while the perceived scene is not
// trustworthy the executive holds (logged and recorded as a hold).
//
// Fault injection (daemon.allow_fault_injection, tests only): `inject` holds the planner's
// decisions or stalls the control thread for a while.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "rhp/app/daemon_config.h"
#include "rhp/rt/arm_controller.h"
#include "rhp/rt/rt_setup.h"

namespace rhp::app {

class PlannerDecisionSource;
class DaemonRecording;
class PerceivedCellSource;

struct DaemonOptions {
  std::string config_path;                      ///< the cell file
  std::string iface;                            ///< overrides can.interface when not empty
  std::string socket_path;                      ///< overrides daemon.socket when not empty
  std::optional<rt::RtSettings> rt;             ///< overrides arm.rt
  std::optional<int> task_seed;                 ///< overrides daemon.task_seed
  std::optional<SceneSourceKind> scene_source;  ///< overrides daemon.scene_source
  std::string virtual_cell_socket;              ///< overrides daemon.virtual_cell_socket
  std::optional<ObservationKind> observation;   ///< overrides daemon.observation
  std::optional<CameraKind> camera_source;      ///< overrides daemon.camera_source
  std::string camera_socket;                    ///< overrides daemon.camera_socket
  std::optional<double> replan_budget_ms;       ///< overrides executive.replan_budget_ms
  std::optional<double> lead_ms;                ///< overrides executive.lead_ms
  std::optional<double> ask_ahead_budget_ms;    ///< overrides executive.ask_ahead_budget_ms
  /// Overrides daemon.sessions_dir and turns recording on when not empty.
  std::string sessions_dir;
  bool no_record = false;  ///< overrides daemon.record: no session is recorded
  bool no_dds = false;     ///< overrides daemon.dds: no DDS participant
  /// Written at exit (JSON): the last status plus the control loop's statistics. Empty: none.
  std::string summary_path;
  /// One video per task (<dir>/task_<k>.avi): the simulated cell after each action, with the
  /// roll-outs of the decision drawn over it (best in green). Empty: none.
  std::string video_dir;
  /// Log sink (one line per call, from any thread; serialised). Default: stderr.
  std::function<void(const std::string&)> log;
};

/// A task the command interface asked for.
struct TaskRequest {
  int target = 0;  ///< object identity of the target (the simulated cell's target is 0)
  std::optional<double> region_x;  ///< region centre (m, cell frame); absent: the task's own
  std::optional<double> region_y;
  std::optional<double> region_radius;
};

class Daemon {
 public:
  /// Loads and validates the configuration (throws config::ConfigError, std::invalid_argument).
  explicit Daemon(DaemonOptions options);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Runs until stopped; returns the process exit code. `signal_fd` is a signalfd for SIGTERM
  /// and SIGINT (blocked by the caller in every thread), or -1 for none.
  int run(int signal_fd);

  /// The command interface's handler (also used by tests): status, start, stop, pause, resume,
  /// inject.
  [[nodiscard]] nlohmann::json handle(const nlohmann::json& request);

  [[nodiscard]] const DaemonSettings& settings() const { return settings_; }

 private:
  enum class Shutdown : int { kNone = 0, kSafe = 1, kQuick = 2 };
  struct Status;
  struct Runner;

  void cell_main();
  void write_summary(const nlohmann::json& stages, const nlohmann::json& loop);
  void log(DaemonLogLevel level, const std::string& line);

  DaemonOptions options_;
  DaemonSettings settings_;
  std::mutex log_mutex_;

  // Requests from the main thread to the cell thread.
  std::mutex request_mutex_;
  std::optional<TaskRequest> pending_task_;
  std::atomic<bool> stop_task_{false};
  std::atomic<bool> paused_{false};
  std::atomic<int> shutdown_{0};
  std::atomic<bool> cancel_waits_{false};  ///< makes the session's waits give up (quick stop)

  // Published by the cell thread.
  std::unique_ptr<Status> status_;
  std::mutex status_mutex_;
  /// The cell thread's camera perception while it exists, for `status` (guarded by
  /// status_mutex_).
  PerceivedCellSource* perceived_ = nullptr;
  /// The camera and perception files as loaded (and checked) at construction.
  struct CameraSetup;
  std::unique_ptr<CameraSetup> camera_setup_;
  std::atomic<bool> ready_{false};
  std::atomic<bool> cell_done_{false};
  std::atomic<int> cell_exit_{kExitOk};
  /// The running session's controller, for the main thread's liveness check (its
  /// cycles_completed() is wait-free); guarded by controller_mutex_ against the session's end.
  std::mutex controller_mutex_;
  const rt::ArmController* controller_ = nullptr;
  rt::ControlLoop* loop_ = nullptr;  ///< for fault injection; guarded by controller_mutex_
  std::mutex planner_mutex_;
  PlannerDecisionSource* planner_ = nullptr;  ///< for fault injection

  double table_size_x_ = 0.0;  ///< m, the simulated cell's table (bounds task regions)
  double table_size_y_ = 0.0;
  std::int64_t started_ns_ = 0;
  /// The run's session (daemon.record): created by the cell thread before the arm comes up,
  /// stopped after the control loop; recording_live_ lets other threads record commands and
  /// events while it runs (nullptr before and after).
  std::unique_ptr<DaemonRecording> recording_;
  std::atomic<DaemonRecording*> recording_live_{nullptr};
  std::mutex recording_mutex_;  ///< against the session's stop while another thread records
  std::thread cell_thread_;
};

/// Resident and locked memory of this process (kB, from /proc/self/status; -1 if unknown).
struct ProcessMemory {
  long rss_kib = -1;
  long locked_kib = -1;
};
[[nodiscard]] ProcessMemory process_memory();

}  // namespace rhp::app
