#pragma once
// rhpd's session recording (docs/session-format.md): one session directory per daemon run,
// <daemon.sessions_dir>/<UTC start, YYYYmmddTHHMMSSZ>-<pid>, with
//  - the manifest (the cell file verbatim, the heuristic and its model file's hash, the build's
//    revision, the clock offsets);
//  - the CAN log of every frame in and out (the session's CanLogger, ArmSessionOptions);
//  - telemetry of every control cycle, from the control thread (rt::CycleTelemetryRecorder);
//  - every scene the executive observed, every decision the planner delivered (with the request
//    it answered: root scene, seed, actions taken, deadline), from the cell thread;
//  - the camera's frames (JPEG) and each frame's perception, from the perception thread;
//  - every command request with its reply (the control socket, DDS) and the daemon's events
//    (task starts and ends, faults, holds, warnings), from any thread.
//
// Threads: scene() and decision() on the cell thread only (one producer); camera_frame() and
// perception() on the perception thread only (one producer); command() and event()
// from any thread (serialised by a mutex: neither is on the real-time path). Nothing here blocks
// on the disk: the recorder's writer thread does the I/O; a full ring drops the record, and the
// session records how many were dropped.

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>

#include "rhp/app/cell_scene_source.h"
#include "rhp/app/planner_decision_source.h"
#include "rhp/hal/camera/frame.h"
#include "rhp/hal/dds/entities.h"
#include "rhp/hal/perception/marker_perception.h"
#include "rhp/recording/session_recorder.h"
#include "rhp/rt/cycle_telemetry.h"
#include "rhp/scene/scene.h"

namespace rhp::app {

struct DaemonRecordingOptions {
  std::string sessions_dir;  ///< parent of the session directories (created if missing)
  std::string config_path;   ///< the cell file, recorded verbatim
  std::string heuristic;     ///< "scripted" or a model file (hashed into the manifest)
  /// Command-line overrides of the cell file (recording::SessionInfo::overrides).
  std::map<std::string, std::string> overrides;
  const lockfree::Clock* clock = nullptr;  ///< the session's time base; nullptr: monotonic
};

/// FNV-1a 64-bit hash of a file's bytes as "fnv1a64:<16 hex digits>". Throws
/// std::runtime_error naming the file if it cannot be read.
[[nodiscard]] std::string hash_file(const std::string& path);

/// The last decision `planner` delivered, as a decision record (docs/session-format.md,
/// decision stream, type 1): the request as the runtime made it, the seed and priors the
/// planner used, what it found, and the exact set of roll-outs behind it (`full_waves`, and
/// `last_wave` when the stop cut the last wave short), which a replay re-runs.
[[nodiscard]] nlohmann::json decision_record_json(const PlannerDecisionSource& planner);

class DaemonRecording {
 public:
  /// Creates the session directory and writes its manifest. Throws recording::SessionError
  /// (naming the path) or std::runtime_error (an unreadable cell or model file).
  explicit DaemonRecording(const DaemonRecordingOptions& options);
  ~DaemonRecording();  ///< stop()
  DaemonRecording(const DaemonRecording&) = delete;
  DaemonRecording& operator=(const DaemonRecording&) = delete;

  [[nodiscard]] const std::string& directory() const noexcept { return recorder_->directory(); }
  /// Where the session's CAN log goes (ArmSessionOptions::can_log_path).
  [[nodiscard]] std::string can_log_path() const { return recorder_->can_log_path(); }
  /// For ArmController::set_cycle_observer, before the loop starts.
  [[nodiscard]] rt::CycleTelemetryRecorder& cycle_observer() noexcept { return *telemetry_; }

  /// Cell thread: one observed scene, stamped `stamp_ns` on the session's clock, with the
  /// camera frame it was perceived in where there is one.
  void scene(std::int64_t stamp_ns, const scene::SceneState& scene,
             const std::optional<FrameStamp>& frame = std::nullopt);
  /// Cell thread: one executed action's stage timing (stage_timing.h; decision stream, type 2).
  void stages(const nlohmann::json& stages);
  /// Cell thread, as the session closes: the stage histograms (decision stream, type 3).
  void stage_summary(const nlohmann::json& summary);
  /// Cell thread: one delivered decision (docs/session-format.md, decision stream).
  void decision(const nlohmann::json& decision);
  /// Perception thread: one camera frame, JPEG-encoded (quality kCameraJpegQuality).
  void camera_frame(const hal::camera::Frame& frame);
  /// Perception thread: what perception made of one frame, finished at `done_ns` (runtime
  /// clock): docs/session-format.md, scene stream, type 2.
  void perception(const hal::perception::ObservedScene& seen, std::int64_t done_ns);
  static constexpr int kCameraJpegQuality = 90;

  /// DDS thread: one sample the daemon published on DDS, as CDR (hal::dds::to_cdr), of the
  /// topic `kind`: dds stream, types 10.. (docs/session-format.md).
  void dds_sample(hal::dds::TopicKind kind, const std::string& cdr);

  /// Any thread: a command request and the reply it got; `origin` e.g. "socket", "dds".
  void command(const std::string& origin, const nlohmann::json& request,
               const nlohmann::json& reply);
  /// Any thread: a daemon event of `kind` ("task", "fault", "hold", "warning", ...).
  void event(const std::string& kind, const std::string& message,
             const nlohmann::json& fields = nlohmann::json::object());

  /// Stops recording: the control thread must no longer cycle into the telemetry observer
  /// (the arm session stopped). Writes out everything and closes the session. Idempotent.
  void stop();
  [[nodiscard]] recording::RecorderStatus status() const { return recorder_->status(); }
  [[nodiscard]] std::uint64_t records_dropped() const { return recorder_->records_dropped(); }

 private:
  void record_json(recording::SessionRecorder::Producer& producer, recording::Stream stream,
                   std::uint16_t type, const nlohmann::json& payload);

  std::unique_ptr<recording::SessionRecorder> recorder_;
  recording::SessionRecorder::Producer* control_ = nullptr;  ///< control thread
  recording::SessionRecorder::Producer* cell_ = nullptr;     ///< cell thread
  recording::SessionRecorder::Producer* camera_ = nullptr;   ///< perception thread
  std::vector<unsigned char> jpeg_;                          ///< camera_frame()'s buffer
  recording::SessionRecorder::Producer* dds_ = nullptr;      ///< DDS thread
  recording::SessionRecorder::Producer* shared_ = nullptr;   ///< any thread, under shared_mutex_
  std::mutex shared_mutex_;
  std::unique_ptr<rt::CycleTelemetryRecorder> telemetry_;
  std::atomic<bool> stopped_{false};
};

}  // namespace rhp::app
