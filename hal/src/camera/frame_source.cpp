#include "rhp/hal/camera/frame_source.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

namespace rhp::hal::camera {
namespace {

bool file_exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

std::int64_t period_of(double rate_hz) {
  return static_cast<std::int64_t>(std::llround(1e9 / rate_hz));
}

/// Waits at most `timeout_ns` (real time) for `fd` to be readable or to report an error; false
/// on a timeout.
bool wait_readable(int fd, std::int64_t timeout_ns) {
  constexpr std::int64_t kNsPerMs = 1'000'000;
  constexpr std::int64_t kLongestNs = std::int64_t{std::numeric_limits<int>::max()} * kNsPerMs;
  const std::int64_t deadline_ns =
      lockfree::monotonic_now_ns() + std::clamp<std::int64_t>(timeout_ns, 0, kLongestNs);
  for (;;) {
    const std::int64_t left_ns = deadline_ns - lockfree::monotonic_now_ns();
    pollfd entry{fd, POLLIN, 0};
    // In ms, rounded up: a timeout below 1 ms still waits, and a frame due at the deadline is seen.
    const auto left_ms = std::clamp<std::int64_t>((left_ns + kNsPerMs - 1) / kNsPerMs, 0,
                                                  std::numeric_limits<int>::max());
    const int ready = ::poll(&entry, 1, static_cast<int>(left_ms));
    if (ready > 0) return true;
    if (ready == 0) return false;
    if (errno != EINTR) return true;  // let the read report what is wrong
  }
}

FrameResult failure(FrameStatus status, std::string error = {}) {
  FrameResult r;
  r.status = status;
  r.error = std::move(error);
  return r;
}

}  // namespace

// ---------------------------------------------------------------------------------------- V4L2

V4l2FrameSource::V4l2FrameSource(const std::string& device, const CameraConfig& config,
                                 lockfree::Clock& clock)
    : device_(device), clock_(clock) {
  if (!file_exists(device)) {
    throw CameraError("camera '" + device +
                      "': no such V4L2 device (no camera connected, or "
                      "another /dev/video* node)");
  }
  if (!capture_.open(device, cv::CAP_V4L2)) {
    throw CameraError("camera '" + device +
                      "': the V4L2 device exists but cannot be opened "
                      "(not a capture device, busy, or no permission)");
  }
  capture_.set(cv::CAP_PROP_FRAME_WIDTH, config.intrinsics.width_px);
  capture_.set(cv::CAP_PROP_FRAME_HEIGHT, config.intrinsics.height_px);
  capture_.set(cv::CAP_PROP_FPS, config.rate_hz);
  // A driver takes the nearest size and rate it offers instead, silently: read both back.
  const int width = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH));
  const int height = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT));
  if (width != config.intrinsics.width_px || height != config.intrinsics.height_px) {
    throw CameraError("camera '" + device + "': delivers " + std::to_string(width) + "x" +
                      std::to_string(height) + ", not the configured " +
                      std::to_string(config.intrinsics.width_px) + "x" +
                      std::to_string(config.intrinsics.height_px) +
                      " (camera.intrinsics): the device does not offer that size");
  }
  const double driver_hz = capture_.get(cv::CAP_PROP_FPS);
  rate_hz_ = driver_hz > 0.0 && std::isfinite(driver_hz) ? driver_hz : config.rate_hz;
  period_ns_ = period_of(rate_hz_);
  poll_fd_ = ::open(device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
}

V4l2FrameSource::~V4l2FrameSource() {
  if (poll_fd_ >= 0) ::close(poll_fd_);
}

FrameResult V4l2FrameSource::next(std::int64_t timeout_ns) {
  if (failed_) return failure(FrameStatus::kError, "camera '" + device_ + "' failed earlier");
  if (streaming_ && poll_fd_ >= 0 && !wait_readable(poll_fd_, timeout_ns)) {
    return failure(FrameStatus::kTimeout);
  }
  capture_.set(cv::CAP_PROP_READ_TIMEOUT_MSEC, static_cast<double>(timeout_ns) / 1e6);
  FrameResult result;
  if (!capture_.grab()) {
    // OpenCV does not tell a timeout from a lost device: a device node that vanished is fatal.
    if (!file_exists(device_)) {
      failed_ = true;
      return failure(FrameStatus::kError, "camera '" + device_ + "' disappeared");
    }
    return failure(FrameStatus::kTimeout);
  }
  streaming_ = true;
  result.frame.capture_ns = clock_.now_ns();
  if (!capture_.retrieve(result.frame.image) || result.frame.image.empty()) {
    failed_ = true;
    return failure(FrameStatus::kError, "camera '" + device_ + "': a grabbed frame did not decode");
  }
  if (last_capture_ns_) {
    const std::int64_t gap = result.frame.capture_ns - *last_capture_ns_;
    const auto periods = static_cast<std::uint64_t>(
        std::max<std::int64_t>(std::llround(static_cast<double>(gap) / period_ns_), 1));
    dropped_ += periods - 1;
    sequence_ += periods;
  }
  last_capture_ns_ = result.frame.capture_ns;
  result.frame.sequence = sequence_;
  result.frame.dropped = dropped_;
  result.status = FrameStatus::kFrame;
  return result;
}

// ---------------------------------------------------------------------------------- video file

VideoFileSource::VideoFileSource(const std::string& path, lockfree::Clock& clock,
                                 VideoFileOptions options)
    : path_(path), clock_(clock), options_(std::move(options)) {
  if (!file_exists(path)) throw CameraError("video file '" + path + "': no such file");
  if (!capture_.open(path, cv::CAP_ANY)) {
    throw CameraError("video file '" + path + "': not a video OpenCV can decode");
  }
  const double fps = capture_.get(cv::CAP_PROP_FPS);
  period_ns_ = period_of(fps > 0.0 && std::isfinite(fps) ? fps : 30.0);
  if (!options_.stamps_path.empty()) {
    std::ifstream in(options_.stamps_path);
    if (!in) throw CameraError("timestamp sidecar '" + options_.stamps_path + "': cannot read");
    std::string line;
    int line_number = 0;
    while (std::getline(in, line)) {
      ++line_number;
      const auto first = line.find_first_not_of(" \t\r");
      if (first == std::string::npos || line[first] == '#') continue;
      std::istringstream fields(line);
      long long sequence = -1;
      long long capture_ns = 0;
      std::string rest;
      const auto where = [&] {
        return "timestamp sidecar '" + options_.stamps_path + "' line " +
               std::to_string(line_number) + " ('" + line + "'): ";
      };
      if (!(fields >> sequence >> capture_ns) || (fields >> rest) || sequence < 0) {
        throw CameraError(where() +
                          "expected '<sequence> <capture_ns>', two integers, the "
                          "sequence >= 0");
      }
      if (!stamps_.empty() && static_cast<std::uint64_t>(sequence) <= stamps_.back().sequence) {
        throw CameraError(where() + "sequence does not increase");
      }
      if (!stamps_.empty() && capture_ns < stamps_.back().capture_ns) {
        throw CameraError(where() + "capture time goes backwards");
      }
      stamps_.push_back(Stamp{static_cast<std::uint64_t>(sequence), capture_ns});
    }
    if (stamps_.empty()) {
      throw CameraError("timestamp sidecar '" + options_.stamps_path + "' holds no stamps");
    }
  }
  open_ns_ = clock_.now_ns();
}

FrameResult VideoFileSource::next(std::int64_t timeout_ns) {
  if (finished_) return failure(*finished_, error_);
  if (!pending_) {
    Frame frame;
    if (!capture_.read(frame.image) || frame.image.empty()) {
      finished_ = FrameStatus::kEnd;
      if (!stamps_.empty() && frames_read_ != stamps_.size()) {
        finished_ = FrameStatus::kError;
        error_ = "video file '" + path_ + "' ended after " + std::to_string(frames_read_) +
                 " frames, its sidecar stamps " + std::to_string(stamps_.size());
      }
      return failure(*finished_, error_);
    }
    if (stamps_.empty()) {
      frame.sequence = frames_read_;
      frame.capture_ns = open_ns_ + static_cast<std::int64_t>(frames_read_) * period_ns_;
    } else {
      if (frames_read_ >= stamps_.size()) {
        finished_ = FrameStatus::kError;
        error_ = "video file '" + path_ + "' holds more frames than its sidecar's " +
                 std::to_string(stamps_.size()) + " stamps";
        return failure(*finished_, error_);
      }
      const Stamp& stamp = stamps_[frames_read_];
      frame.sequence = stamp.sequence;
      frame.capture_ns = stamp.capture_ns;
      // Frames missing from the recording: the sequence's gaps since the first frame.
      frame.dropped = stamp.sequence - stamps_.front().sequence - frames_read_;
    }
    ++frames_read_;
    pending_ = std::move(frame);
  }
  if (options_.paced) {
    const std::int64_t first_ns = stamps_.empty() ? open_ns_ : stamps_.front().capture_ns;
    const std::int64_t due_ns = open_ns_ + (pending_->capture_ns - first_ns);
    const std::int64_t now_ns = clock_.now_ns();
    if (due_ns > now_ns + timeout_ns) {
      clock_.sleep_until_ns(now_ns + timeout_ns);
      return failure(FrameStatus::kTimeout);
    }
    clock_.sleep_until_ns(due_ns);
  }
  FrameResult result;
  result.status = FrameStatus::kFrame;
  result.frame = std::move(*pending_);
  pending_.reset();
  return result;
}

// ------------------------------------------------------------------------------ virtual camera

VirtualCameraSource::VirtualCameraSource(const CameraConfig& config, SceneProvider scene_provider,
                                         lockfree::Clock& clock, std::uint64_t seed)
    : renderer_(config),
      scene_provider_(std::move(scene_provider)),
      clock_(clock),
      seed_(seed),
      origin_ns_(clock.now_ns()),
      period_ns_(period_of(config.rate_hz)) {}

FrameResult VirtualCameraSource::next(std::int64_t timeout_ns) {
  const std::int64_t due_ns = origin_ns_ + static_cast<std::int64_t>(next_sequence_) * period_ns_;
  std::int64_t now_ns = clock_.now_ns();
  if (due_ns > now_ns) {
    if (due_ns > now_ns + timeout_ns) {
      clock_.sleep_until_ns(now_ns + timeout_ns);
      return failure(FrameStatus::kTimeout);
    }
    clock_.sleep_until_ns(due_ns);
    now_ns = std::max(clock_.now_ns(), due_ns);
  }
  // The newest exposure whose time has come; the ones between were never read.
  const auto newest = static_cast<std::uint64_t>((now_ns - origin_ns_) / period_ns_);
  dropped_ += newest - next_sequence_;
  FrameResult result;
  result.status = FrameStatus::kFrame;
  result.frame.sequence = newest;
  result.frame.capture_ns = origin_ns_ + static_cast<std::int64_t>(newest) * period_ns_;
  result.frame.dropped = dropped_;
  result.frame.image = renderer_.render(scene_provider_(), seed_ * 0x9E3779B97F4A7C15ULL + newest);
  next_sequence_ = newest + 1;
  return result;
}

}  // namespace rhp::hal::camera
