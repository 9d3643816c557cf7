#pragma once
// Scenes seen through the camera (daemon.observation: camera): a CellSceneSource whose objects
// come from marker perception (rhp/hal/perception/marker_perception.h) on the frames of a camera,
// while the cell it decorates keeps what a camera does not see — the task's catalogue and lay-out
// (prepare, lay_out, clear), the tool (from the arm's measured joints) and, for reports that say
// so, the ground truth.
//
// Cameras (PerceivedSourceOptions::camera):
//  - kVirtual: rendered inside rhpd from the decorated cell's executed world at the camera's
//    rate (hal::camera::VirtualCameraSource);
//  - kSocket: frames served by `rhp virtual-cell --camera-socket` (hal::camera::FrameServer);
//  - kV4l2: a V4L2 device.
// Without a calibration file the source calibrates itself at start from the camera's first
// frames of the empty table (as `rhp calibrate` does): the table must be clear then.
//
// What latest() passes on: the newest perceived frame, judged. Every object of the laid-out task
// must be seen and plausible; otherwise latest() returns false and the executive holds (it asks
// again on its next pass). Two problems are observations rather than doubts: an object seen
// beyond the table edge, and an object lost from view whose last accepted pose was within
// kDropEdgeMarginM of an edge — both are passed on as dropped (the task's judgement ends it).
// Every change of the blocking problems (their kinds and markers, not their numbers) is
// reported once through `on_hold` (a hold begins or changes, or ends with an empty list).
//
// Threads: a perception thread of its own reads the camera and perceives every frame it gets;
// the CellSceneSource calls (prepare, lay_out, clear, truth, latest) come from the daemon's cell
// thread. `on_frame` and `on_perceived` run on the perception thread.

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "rhp/app/cell_scene_source.h"
#include "rhp/app/daemon_config.h"
#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/frame_source.h"
#include "rhp/hal/perception/calibration.h"
#include "rhp/hal/perception/marker_perception.h"
#include "rhp/lockfree/clock.h"

namespace rhp::app {

/// A lost object whose last accepted centre was this close to a table edge (m) has fallen off.
inline constexpr double kDropEdgeMarginM = 0.06;

struct PerceivedSourceOptions {
  CameraKind camera = CameraKind::kVirtual;
  std::string camera_socket;  ///< kSocket
  std::string camera_device;  ///< kV4l2
  hal::camera::CameraConfig camera_config;
  hal::perception::PerceptionConfig perception;
  /// Empty: calibrate from `calibration_frames` frames of the empty table at start.
  std::string calibration_file;
  int calibration_frames = 10;
  /// The runtime clock: frames are stamped on it (a virtual camera runs on it).
  lockfree::Clock* clock = nullptr;
  std::uint64_t seed = 1;  ///< the virtual camera's noise
  /// Every frame the camera delivered (the recording), once perception is done with it.
  std::function<void(const hal::camera::Frame&)> on_frame;
  /// Every frame's perception with the runtime clock's time it finished (the recording).
  std::function<void(const hal::perception::ObservedScene&, std::int64_t done_ns)> on_perceived;
  /// A hold begins (the blocking problems, with their numbers) or ends (empty).
  std::function<void(const std::vector<std::string>&)> on_hold;
};

/// Counters of the perception thread (any thread).
struct PerceptionStats {
  std::uint64_t frames = 0;           ///< frames perceived
  std::uint64_t frames_dropped = 0;   ///< the camera's count of frames never delivered
  std::uint64_t untrustworthy = 0;    ///< frames with a blocking problem
  double last_latency_ms = 0.0;       ///< capture to perceived, newest frame
  bool holding = false;               ///< the newest frame's scene is not passed on
  std::vector<std::string> problems;  ///< the newest frame's blocking problems
  std::string camera;                 ///< the frame source's description
  std::string failure;                ///< why the camera stopped, if it did
  double calibration_rms_px = 0.0;
};

class PerceivedCellSource final : public CellSceneSource {
 public:
  /// Opens the camera, calibrates (or loads the calibration) and starts perceiving. Throws
  /// CellSceneSourceError naming the camera or file and the reason (a table size in the camera
  /// file that differs from the cell's, a calibration that fails).
  PerceivedCellSource(std::unique_ptr<CellSceneSource> cell, PerceivedSourceOptions options);
  ~PerceivedCellSource() override;
  PerceivedCellSource(const PerceivedCellSource&) = delete;
  PerceivedCellSource& operator=(const PerceivedCellSource&) = delete;

  sim::Task prepare(int index, const RegionOverride& region) override;
  void lay_out() override;
  void clear() override;
  bool truth(scene::SceneState& out, bool& at_rest) override { return cell_->truth(out, at_rest); }
  bool latest(scene::SceneState& out) override;
  [[nodiscard]] std::string describe() const override;

  [[nodiscard]] PerceptionStats stats() const;

  /// The camera frame behind the scene latest() returned last (its sequence, capture stamp and
  /// when perception finished, runtime clock); nullopt before the first. Cell thread.
  [[nodiscard]] std::optional<FrameStamp> last_returned_frame() const override {
    return last_returned_;
  }

 private:
  void run();
  /// The perceived frame `seen` as the scene latest() passes on; false (and `blocking` filled)
  /// while it must not be acted on. Under mutex_.
  bool judge(const hal::perception::ObservedScene& seen, scene::SceneState& out,
             std::vector<std::string>& blocking, std::vector<std::string>& blocking_keys);

  std::unique_ptr<CellSceneSource> cell_;
  PerceivedSourceOptions options_;
  std::unique_ptr<hal::camera::FrameSource> camera_;
  hal::perception::CameraCalibration calibration_;
  std::unique_ptr<hal::perception::MarkerPerception> perception_;

  mutable std::mutex mutex_;  // guards everything below
  sim::Task prepared_;
  bool laid_out_ = false;
  std::uint64_t layout_generation_ = 0;  ///< a frame perceived before the lay-out is not used
  /// The lay-out's time on the clock: a frame captured before it shows the previous table.
  /// (A socket camera's stamps are its server's CLOCK_MONOTONIC, as the runtime clock is.)
  std::int64_t layout_ns_ = 0;
  bool registry_pending_ = false;
  hal::perception::ObjectRegistry registry_;
  bool have_scene_ = false;
  scene::SceneState newest_;  ///< objects only (poses, dropped); the tool comes from the cell
  FrameStamp newest_frame_;   ///< the frame behind newest_
  std::optional<FrameStamp> last_returned_;          ///< cell thread only
  std::map<int, scene::SceneObject> last_accepted_;  ///< per id, for the drop judgement
  PerceptionStats stats_;

  std::atomic<bool> stopping_{false};
  std::thread thread_;
};

}  // namespace rhp::app
