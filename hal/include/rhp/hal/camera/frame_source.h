#pragma once
// Where frames come from: the camera on the robot (V4L2), a recorded video file (replay), or the
// virtual camera (simulation). One interface; every frame carries its capture time on the
// runtime's lockfree::Clock, its sequence and the count of frames dropped so far (frame.h).
//
// Lifecycle: a source is ready once constructed (constructors throw CameraError with the device
// or file and the reason); next() is then called from one thread. Not thread-safe.

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/videoio.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/frame.h"
#include "rhp/hal/camera/virtual_camera.h"
#include "rhp/lockfree/clock.h"
#include "rhp/scene/scene.h"

namespace rhp::hal::camera {

class CameraError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class FrameStatus {
  kFrame,    ///< `frame` holds the next frame
  kTimeout,  ///< no frame within the timeout; call again
  kEnd,      ///< the source is exhausted (end of a video file); every later call says so too
  kError,    ///< the source failed (`error` says why); every later call says so too
};

struct FrameResult {
  FrameStatus status = FrameStatus::kError;
  Frame frame;
  std::string error;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  /// The next frame, waiting at most `timeout_ns` on the source's clock.
  [[nodiscard]] virtual FrameResult next(std::int64_t timeout_ns) = 0;
  /// "v4l2:/dev/video0", "file:session.avi", "virtual" — for logs.
  [[nodiscard]] virtual std::string describe() const = 0;
};

/// A V4L2 camera through OpenCV (cv::VideoCapture with CAP_V4L2), at the configured resolution,
/// and at the configured rate if the driver offers it, else at the rate the driver picks instead
/// (the nearest it has; rate_hz()). capture_ns is the clock's time when the frame was taken from
/// the driver (it trails the exposure by the transfer time). Dropped frames are estimated from
/// the stamps: a gap of n periods of rate_hz() counts n - 1 dropped. next() waits at most its
/// timeout (real time) for the driver's next buffer, polling a second descriptor of the device:
/// OpenCV's V4L2 backend ignores a read timeout and blocks for its own (10 s). Only the first
/// call, which starts the stream, can wait that long.
class V4l2FrameSource final : public FrameSource {
 public:
  /// `device`: a path (/dev/video0). Throws CameraError naming the device if it does not exist,
  /// cannot be opened (no V4L2 capture node), or does not offer the configured size (the
  /// intrinsics hold for that size only).
  V4l2FrameSource(const std::string& device, const CameraConfig& config, lockfree::Clock& clock);
  ~V4l2FrameSource() override;
  V4l2FrameSource(const V4l2FrameSource&) = delete;
  V4l2FrameSource& operator=(const V4l2FrameSource&) = delete;
  [[nodiscard]] FrameResult next(std::int64_t timeout_ns) override;
  [[nodiscard]] std::string describe() const override { return "v4l2:" + device_; }
  /// The frame rate the driver runs at (Hz): the configured one, or the driver's nearest.
  [[nodiscard]] double rate_hz() const { return rate_hz_; }

 private:
  std::string device_;
  lockfree::Clock& clock_;
  cv::VideoCapture capture_;
  /// The device opened once more, only to poll() for a filled buffer (-1: could not be opened;
  /// next() then blocks in OpenCV). V4L2 lets any descriptor of a node poll the streaming queue.
  int poll_fd_ = -1;
  bool streaming_ = false;  ///< a frame was grabbed: the stream runs and poll() can wait on it
  double rate_hz_ = 0.0;
  std::int64_t period_ns_ = 0;  ///< 1 / rate_hz_
  std::uint64_t sequence_ = 0;
  std::uint64_t dropped_ = 0;
  std::optional<std::int64_t> last_capture_ns_;
  bool failed_ = false;
};

/// Options of a VideoFileSource.
struct VideoFileOptions {
  /// Timestamp sidecar: one line per frame of the video, in order, "<sequence> <capture_ns>"
  /// (decimal integers; '#' starts a comment line). Sequences increase strictly (a gap is
  /// dropped frames), stamps never decrease. Empty: no sidecar; frames are stamped at the clock's
  /// time of opening plus k / the video's frame rate, sequence k.
  std::string stamps_path;
  /// Deliver frames at their recorded pace on the clock (relative to the first frame, from the
  /// time of opening); false: as fast as next() is called.
  bool paced = false;
};

/// A recorded video (any container/codec OpenCV decodes, e.g. MJPG in AVI). With a sidecar the
/// frames carry the recorded stamps and sequences verbatim (a replay runs on the recorded time
/// base, e.g. a ManualClock set to it).
class VideoFileSource final : public FrameSource {
 public:
  /// Throws CameraError naming the file if it is missing or not decodable, and naming the sidecar
  /// and line for a malformed sidecar.
  VideoFileSource(const std::string& path, lockfree::Clock& clock, VideoFileOptions options = {});
  [[nodiscard]] FrameResult next(std::int64_t timeout_ns) override;
  [[nodiscard]] std::string describe() const override { return "file:" + path_; }

 private:
  struct Stamp {
    std::uint64_t sequence;
    std::int64_t capture_ns;
  };
  std::string path_;
  lockfree::Clock& clock_;
  VideoFileOptions options_;
  cv::VideoCapture capture_;
  std::vector<Stamp> stamps_;
  std::int64_t open_ns_ = 0;
  std::int64_t period_ns_ = 0;
  std::uint64_t frames_read_ = 0;
  std::optional<Frame> pending_;  ///< read but not yet due (paced)
  std::optional<FrameStatus> finished_;
  std::string error_;
};

/// The virtual camera: a camera that runs at the configured rate on the clock, frame k exposed
/// at open + k * period, whether or not anyone reads it. next() delivers the newest frame whose
/// time has come and was not delivered yet, rendering the scene the provider returns at that
/// moment; frames whose time passed while the consumer was busy are dropped (counted). Waiting
/// sleeps on the clock, so on a ManualClock the camera runs on virtual time.
class VirtualCameraSource final : public FrameSource {
 public:
  using SceneProvider = std::function<scene::SceneState()>;
  VirtualCameraSource(const CameraConfig& config, SceneProvider scene_provider,
                      lockfree::Clock& clock, std::uint64_t seed = 1);
  [[nodiscard]] FrameResult next(std::int64_t timeout_ns) override;
  [[nodiscard]] std::string describe() const override { return "virtual"; }

  [[nodiscard]] std::int64_t period_ns() const { return period_ns_; }
  [[nodiscard]] const VirtualCameraRenderer& renderer() const { return renderer_; }

 private:
  VirtualCameraRenderer renderer_;
  SceneProvider scene_provider_;
  lockfree::Clock& clock_;
  std::uint64_t seed_;
  std::int64_t origin_ns_;
  std::int64_t period_ns_;
  std::uint64_t next_sequence_ = 0;  ///< first frame not yet delivered or dropped
  std::uint64_t dropped_ = 0;
};

}  // namespace rhp::hal::camera
