// V4l2FrameSource on a real V4L2 device: the capture node of the kernel's vivid test driver (a
// virtual webcam drawing a test pattern), which the VM of tools/vcan_vm.sh loads. Registered as
// one ctest entry that runs this binary inside that VM (tests/hal/CMakeLists.txt); on a host
// without vivid every case fails, it does not skip.
#include <dirent.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "rhp/hal/camera/camera_config.h"
#include "rhp/hal/camera/frame_source.h"
#include "rhp/lockfree/clock.h"

namespace {

using rhp::hal::camera::CameraConfig;
using rhp::hal::camera::CameraError;
using rhp::hal::camera::FrameResult;
using rhp::hal::camera::FrameStatus;
using rhp::hal::camera::V4l2FrameSource;
using rhp::lockfree::kNsPerSecond;
using rhp::lockfree::MonotonicClock;

constexpr const char* kWhereToRun =
    "no vivid capture node: this test must run inside the VM of tools/vcan_vm.sh (it loads vivid)";

CameraConfig shipped_camera() {
  return rhp::hal::camera::load_camera_config(std::string(RHP_CONFIG_DIR) + "/camera.yaml");
}

/// A V4L2 node of the vivid driver: /dev/videoN and its /sys/class/video4linux/videoN/name.
struct VideoNode {
  std::string path;
  std::string name;
  std::uint32_t device_caps = 0;  ///< V4L2_CAP_* of this node (VIDIOC_QUERYCAP)
};

/// The node's own capabilities (V4L2_CAP_*), or nullopt if it cannot be opened or is no V4L2
/// device.
std::optional<std::uint32_t> query_device_caps(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
  if (fd < 0) return std::nullopt;
  v4l2_capability cap{};
  const bool ok = ::ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0;
  ::close(fd);
  if (!ok) return std::nullopt;
  return (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0 ? cap.device_caps : cap.capabilities;
}

/// Every /dev/videoN whose sysfs name contains "vivid", by increasing N.
std::vector<VideoNode> vivid_video_nodes() {
  std::vector<int> numbers;
  if (DIR* dir = ::opendir("/sys/class/video4linux")) {
    while (const dirent* entry = ::readdir(dir)) {
      int n = -1;
      char tail = 0;
      if (std::sscanf(entry->d_name, "video%d%c", &n, &tail) == 1) numbers.push_back(n);
    }
    ::closedir(dir);
  }
  std::sort(numbers.begin(), numbers.end());
  std::vector<VideoNode> nodes;
  for (const int n : numbers) {
    const std::string base = "video" + std::to_string(n);
    std::string name;
    std::getline(std::ifstream("/sys/class/video4linux/" + base + "/name"), name);
    if (name.find("vivid") == std::string::npos) continue;
    const std::string path = "/dev/" + base;
    const auto caps = query_device_caps(path);
    if (caps) nodes.push_back(VideoNode{path, name, *caps});
  }
  return nodes;
}

/// The first vivid node that captures video (V4L2_CAP_VIDEO_CAPTURE), or nullopt.
std::optional<VideoNode> vivid_capture_node() {
  for (const VideoNode& node : vivid_video_nodes()) {
    if ((node.device_caps & V4L2_CAP_VIDEO_CAPTURE) != 0) return node;
  }
  return std::nullopt;
}

/// The first vivid /dev/videoN node that does not capture video (vivid's video output), or
/// nullopt.
std::optional<VideoNode> vivid_non_capture_node() {
  for (const VideoNode& node : vivid_video_nodes()) {
    if ((node.device_caps & (V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_VIDEO_CAPTURE_MPLANE)) == 0) {
      return node;
    }
  }
  return std::nullopt;
}

/// The rate the driver streams the capture node at now (VIDIOC_G_PARM's time per frame), in Hz;
/// nullopt if it does not tell. Read through a second file descriptor: V4L2 allows that while
/// another one streams.
std::optional<double> driver_frame_rate_hz(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
  if (fd < 0) return std::nullopt;
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  const bool ok = ::ioctl(fd, VIDIOC_G_PARM, &parm) == 0;
  ::close(fd);
  const v4l2_fract& per_frame = parm.parm.capture.timeperframe;
  if (!ok || per_frame.numerator == 0 || per_frame.denominator == 0) return std::nullopt;
  return static_cast<double>(per_frame.denominator) / per_frame.numerator;
}

/// The next frame, allowing `attempts` timeouts of `timeout_ns` each (the first frame of a
/// stream takes longest: the driver starts streaming on the first read).
FrameResult next_frame(V4l2FrameSource& source, std::int64_t timeout_ns, int attempts = 5) {
  FrameResult result;
  for (int i = 0; i < attempts; ++i) {
    result = source.next(timeout_ns);
    if (result.status != FrameStatus::kTimeout) break;
  }
  return result;
}

TEST(V4l2Vivid, DeliversFramesOfTheConfiguredSizeStampedOnTheClock) {
  const auto node = vivid_capture_node();
  ASSERT_TRUE(node) << kWhereToRun;
  std::printf("vivid capture node: %s (%s)\n", node->path.c_str(), node->name.c_str());
  const CameraConfig config = shipped_camera();
  ASSERT_EQ(config.intrinsics.width_px, 640);
  ASSERT_EQ(config.intrinsics.height_px, 480);
  MonotonicClock clock;
  V4l2FrameSource source(node->path, config, clock);
  EXPECT_EQ(source.describe(), "v4l2:" + node->path);

  constexpr int kFrames = 20;
  std::optional<rhp::hal::camera::Frame> previous;
  for (int i = 0; i < kFrames; ++i) {
    FrameResult result = next_frame(source, kNsPerSecond);
    ASSERT_EQ(result.status, FrameStatus::kFrame) << "frame " << i << ": " << result.error;
    const std::int64_t returned_ns = clock.now_ns();
    const auto& frame = result.frame;
    ASSERT_EQ(frame.image.cols, config.intrinsics.width_px) << "frame " << i;
    ASSERT_EQ(frame.image.rows, config.intrinsics.height_px) << "frame " << i;
    ASSERT_EQ(frame.image.type(), CV_8UC3) << "frame " << i << ": 3-channel BGR expected";
    EXPECT_LE(frame.capture_ns, returned_ns) << "frame " << i;
    EXPECT_LT(returned_ns - frame.capture_ns, kNsPerSecond) << "frame " << i;
    if (previous) {
      EXPECT_GT(frame.sequence, previous->sequence) << "frame " << i;
      EXPECT_GE(frame.capture_ns, previous->capture_ns) << "frame " << i;
      EXPECT_GE(frame.dropped, previous->dropped) << "frame " << i;
    } else {
      EXPECT_EQ(frame.sequence, 0u);
    }
    // vivid draws a test pattern (colour bars): never one value over the whole image.
    double lowest = 0.0;
    double highest = 0.0;
    cv::minMaxLoc(frame.image.reshape(1), &lowest, &highest);
    EXPECT_GE(highest - lowest, 64.0) << "frame " << i << " is (nearly) uniform";
    cv::Scalar mean;
    cv::Scalar stddev;
    cv::meanStdDev(frame.image, mean, stddev);
    EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 30.0) << "frame " << i << " has no pattern";
    previous = frame;
  }
  std::printf("%d frames of %dx%d; last sequence %llu, %llu counted dropped\n", kFrames,
              previous->image.cols, previous->image.rows,
              static_cast<unsigned long long>(previous->sequence),
              static_cast<unsigned long long>(previous->dropped));
}

/// What a source delivered over about 2 s of its clock, after its first two frames.
struct RateMeasurement {
  double driver_hz = 0.0;    ///< VIDIOC_G_PARM's rate while streaming
  double source_hz = 0.0;    ///< the source's rate_hz()
  double measured_hz = 0.0;  ///< frames delivered / their stamps' span
  double sequence_hz = 0.0;  ///< sequence advance / the same span (frames produced, per the source)
};

/// Streams `node` with `config` for about 2 s and prints what it measured.
RateMeasurement measure_rate(const std::string& node, const CameraConfig& config) {
  RateMeasurement m;
  MonotonicClock clock;
  V4l2FrameSource source(node, config, clock);
  // Streaming starts with the first read; the rate is taken from the second frame on.
  FrameResult first = next_frame(source, kNsPerSecond);
  EXPECT_EQ(first.status, FrameStatus::kFrame) << first.error;
  first = next_frame(source, kNsPerSecond);
  EXPECT_EQ(first.status, FrameStatus::kFrame) << first.error;
  if (first.status != FrameStatus::kFrame) return m;
  const auto driver_hz = driver_frame_rate_hz(node);
  EXPECT_TRUE(driver_hz) << node << ": VIDIOC_G_PARM gives no time per frame";
  if (!driver_hz) return m;
  m.driver_hz = *driver_hz;
  m.source_hz = source.rate_hz();
  EXPECT_NEAR(m.source_hz, m.driver_hz, 0.01) << "the source's rate is not the driver's";

  constexpr std::int64_t kWindowNs = 2 * kNsPerSecond;
  int frames_after_first = 0;
  std::int64_t last_capture_ns = first.frame.capture_ns;
  std::uint64_t last_sequence = first.frame.sequence;
  while (last_capture_ns - first.frame.capture_ns < kWindowNs) {
    const FrameResult result = next_frame(source, kNsPerSecond);
    EXPECT_EQ(result.status, FrameStatus::kFrame) << result.error;
    if (result.status != FrameStatus::kFrame) return m;
    ++frames_after_first;
    last_capture_ns = result.frame.capture_ns;
    last_sequence = result.frame.sequence;
  }
  const double seconds =
      static_cast<double>(last_capture_ns - first.frame.capture_ns) / kNsPerSecond;
  m.measured_hz = frames_after_first / seconds;
  m.sequence_hz = static_cast<double>(last_sequence - first.frame.sequence) / seconds;
  std::printf(
      "configured %.2f Hz, driver %.2f Hz, source %.2f Hz: delivered %d frames in %.3f s = %.2f "
      "Hz; sequence "
      "advanced %llu = %.2f Hz\n",
      config.rate_hz, m.driver_hz, m.source_hz, frames_after_first, seconds, m.measured_hz,
      static_cast<unsigned long long>(last_sequence - first.frame.sequence), m.sequence_hz);
  return m;
}

TEST(V4l2Vivid, RunsAtAboutTheDriversFrameRate) {
  const auto node = vivid_capture_node();
  ASSERT_TRUE(node) << kWhereToRun;
  const RateMeasurement m = measure_rate(node->path, shipped_camera());
  ASSERT_GT(m.measured_hz, 0.0);
  ::testing::Test::RecordProperty("driver_rate_hz", std::to_string(m.driver_hz));
  ::testing::Test::RecordProperty("measured_rate_hz", std::to_string(m.measured_hz));
  // Generous: under emulation (TCG) the driver's frame generation and the YUYV -> BGR conversion
  // are slow, so frames can arrive late or be lost; faster than the driver is never right.
  EXPECT_GE(m.measured_hz, 0.25 * m.driver_hz);
  EXPECT_LE(m.measured_hz, 1.25 * m.driver_hz);
  // The sequence counts the driver's frames, delivered or not.
  EXPECT_GE(m.sequence_hz, 0.75 * m.driver_hz);
  EXPECT_LE(m.sequence_hz, 1.25 * m.driver_hz);
}

TEST(V4l2Vivid, CountsTheDriversFramesWhenItRefusesTheConfiguredRate) {
  const auto node = vivid_capture_node();
  ASSERT_TRUE(node) << kWhereToRun;
  // vivid's webcam offers at most 25 Hz at 640x480: the driver takes the nearest rate it has.
  CameraConfig config = shipped_camera();
  config.rate_hz = 60.0;
  const RateMeasurement m = measure_rate(node->path, config);
  ASSERT_GT(m.measured_hz, 0.0);
  ASSERT_LT(m.driver_hz, 0.9 * config.rate_hz) << "vivid took 60 Hz: the case tests nothing";
  // Sequence gaps are periods of the driver's rate, not of the configured one.
  EXPECT_GE(m.sequence_hz, 0.75 * m.driver_hz);
  EXPECT_LE(m.sequence_hz, 1.25 * m.driver_hz);
}

TEST(V4l2Vivid, RefusesASizeTheDeviceDoesNotOffer) {
  const auto node = vivid_capture_node();
  ASSERT_TRUE(node) << kWhereToRun;
  // vivid's webcam sizes: 320x180, 640x360, 640x480, 1280x720, 1920x1080, 3840x2160.
  CameraConfig config = shipped_camera();
  config.intrinsics.width_px = 800;
  config.intrinsics.height_px = 600;
  MonotonicClock clock;
  try {
    V4l2FrameSource source(node->path, config, clock);
    const FrameResult result = next_frame(source, kNsPerSecond);
    ADD_FAILURE() << "opened " << node->path << " at 800x600; the first frame is "
                  << result.frame.image.cols << "x" << result.frame.image.rows;
  } catch (const CameraError& e) {
    const std::string message = e.what();
    std::printf("800x600 refused: %s\n", message.c_str());
    EXPECT_NE(message.find(node->path), std::string::npos) << message;
    EXPECT_NE(message.find("800x600"), std::string::npos) << message;
  }
}

/// Sets the control of the node named `control_name` (VIDIOC_QUERY_EXT_CTRL's name) to `value`
/// through a second file descriptor; false if the node has no such control or refuses the value.
bool set_control_by_name(const std::string& path, const std::string& control_name, int value) {
  const int fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
  if (fd < 0) return false;
  bool done = false;
  v4l2_query_ext_ctrl query{};
  query.id = V4L2_CTRL_FLAG_NEXT_CTRL;
  while (!done && ::ioctl(fd, VIDIOC_QUERY_EXT_CTRL, &query) == 0) {
    if (control_name == query.name) {
      v4l2_control control{};
      control.id = query.id;
      control.value = value;
      done = ::ioctl(fd, VIDIOC_S_CTRL, &control) == 0;
      break;
    }
    query.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
  }
  ::close(fd);
  return done;
}

TEST(V4l2Vivid, TimesOutWhileTheDriverDeliversNothingAndRecovers) {
  const auto node = vivid_capture_node();
  ASSERT_TRUE(node) << kWhereToRun;
  MonotonicClock clock;
  V4l2FrameSource source(node->path, shipped_camera(), clock);
  FrameResult first = next_frame(source, kNsPerSecond);
  ASSERT_EQ(first.status, FrameStatus::kFrame) << first.error;
  // vivid's "Percentage of Dropped Buffers" at 100: the driver fills no buffer any more.
  constexpr const char* kDropControl = "Percentage of Dropped Buffers";
  ASSERT_TRUE(set_control_by_name(node->path, kDropControl, 100)) << node->path;
  constexpr std::int64_t kTimeoutNs = 300'000'000;
  FrameResult result;
  std::int64_t waited_ns = 0;
  int frames_before_timeout = 0;
  // Buffers the driver filled before the control changed still come out first.
  for (; frames_before_timeout < 20; ++frames_before_timeout) {
    const std::int64_t start_ns = clock.now_ns();
    result = source.next(kTimeoutNs);
    waited_ns = clock.now_ns() - start_ns;
    if (result.status != FrameStatus::kFrame) break;
  }
  std::printf("after %d buffered frames: status %d after %.3f s (timeout %.3f s)\n",
              frames_before_timeout, static_cast<int>(result.status),
              static_cast<double>(waited_ns) / kNsPerSecond,
              static_cast<double>(kTimeoutNs) / kNsPerSecond);
  EXPECT_EQ(result.status, FrameStatus::kTimeout) << result.error;
  EXPECT_GE(waited_ns, kTimeoutNs / 2);
  EXPECT_LT(waited_ns, kTimeoutNs + kNsPerSecond) << "the read timeout is not honoured";
  ASSERT_TRUE(set_control_by_name(node->path, kDropControl, 0)) << node->path;
  const FrameResult again = next_frame(source, kNsPerSecond);
  EXPECT_EQ(again.status, FrameStatus::kFrame)
      << "no frame after the driver resumed: " << again.error;
  if (again.status == FrameStatus::kFrame) {
    EXPECT_GT(again.frame.sequence, first.frame.sequence);
    EXPECT_GT(again.frame.dropped, first.frame.dropped) << "the frames vivid dropped";
  }
}

void expect_refused_naming(const std::string& path) {
  MonotonicClock clock;
  try {
    V4l2FrameSource source(path, shipped_camera(), clock);
    ADD_FAILURE() << "opened " << path << " as a camera";
  } catch (const CameraError& e) {
    const std::string message = e.what();
    std::printf("%s refused: %s\n", path.c_str(), message.c_str());
    EXPECT_NE(message.find(path), std::string::npos) << message;
  }
}

TEST(V4l2Vivid, RefusesNodesThatAreNotCaptureDevices) {
  ASSERT_TRUE(vivid_capture_node()) << kWhereToRun;
  expect_refused_naming("/dev/null");
  const auto output_node = vivid_non_capture_node();
  ASSERT_TRUE(output_node) << "vivid has no video node without capture (its video output)";
  std::printf("vivid non-capture node: %s (%s)\n", output_node->path.c_str(),
              output_node->name.c_str());
  expect_refused_naming(output_node->path);
}

}  // namespace
