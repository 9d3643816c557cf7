// Frame sources: the virtual camera on virtual time (rate, drops, timeouts), a video file
// written here with its timestamp sidecar, and the V4L2 source's error on a missing device.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <opencv2/videoio.hpp>

#include "rhp/hal/camera/frame_source.h"
#include "rhp/hal/perception/marker_perception.h"
#include "rhp/lockfree/clock.h"
#include "test_perception_support.h"

namespace rhp {
namespace {

using hal::camera::CameraError;
using hal::camera::FrameStatus;
using hal::camera::VideoFileOptions;
using hal::camera::VideoFileSource;
using hal::camera::VirtualCameraSource;

constexpr std::int64_t kSecondNs = 1'000'000'000;

TEST(VirtualCameraSource, RunsAtItsRateAndCountsFramesTheConsumerMissed) {
  lockfree::ManualClock clock(5 * kSecondNs);
  int renders = 0;
  VirtualCameraSource source(
      perception_test::shipped_camera(),
      [&] {
        ++renders;
        return perception_test::three_object_scene();
      },
      clock);
  const std::int64_t period = source.period_ns();
  EXPECT_EQ(period, 33'333'333);  // 30 Hz

  auto first = source.next(kSecondNs);
  ASSERT_EQ(first.status, FrameStatus::kFrame);
  EXPECT_EQ(first.frame.sequence, 0u);
  EXPECT_EQ(first.frame.capture_ns, 5 * kSecondNs);
  EXPECT_EQ(first.frame.dropped, 0u);
  EXPECT_EQ(first.frame.image.size(), cv::Size(640, 480));

  // The next exposure is a period away: it waits on the clock for it.
  auto second = source.next(kSecondNs);
  ASSERT_EQ(second.status, FrameStatus::kFrame);
  EXPECT_EQ(second.frame.sequence, 1u);
  EXPECT_EQ(second.frame.capture_ns, 5 * kSecondNs + period);
  EXPECT_EQ(clock.now_ns(), 5 * kSecondNs + period);

  // A slow consumer: 3.5 periods pass; exposures 2 and 3 were never read, 4 is the newest.
  clock.advance(period * 7 / 2);
  auto late = source.next(kSecondNs);
  ASSERT_EQ(late.status, FrameStatus::kFrame);
  EXPECT_EQ(late.frame.sequence, 4u);
  EXPECT_EQ(late.frame.dropped, 2u);
  EXPECT_EQ(late.frame.capture_ns, 5 * kSecondNs + 4 * period);
  EXPECT_EQ(renders, 3);  // dropped frames are never rendered

  // Exposure 5 is due in half a period: a 1 ms timeout expires first, on the clock.
  const std::int64_t before = clock.now_ns();
  EXPECT_EQ(source.next(1'000'000).status, FrameStatus::kTimeout);
  EXPECT_EQ(clock.now_ns(), before + 1'000'000);
  auto fifth = source.next(kSecondNs);
  ASSERT_EQ(fifth.status, FrameStatus::kFrame);
  EXPECT_EQ(fifth.frame.sequence, 5u);
  EXPECT_EQ(fifth.frame.dropped, 2u);
}

class VideoFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // One file pair per case: ctest runs the cases as separate processes, possibly at once.
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    video_ = ::testing::TempDir() + "/frame_source_" + name + ".avi";
    stamps_ = ::testing::TempDir() + "/frame_source_" + name + ".stamps";
    const hal::camera::VirtualCameraRenderer renderer(perception_test::shipped_camera());
    cv::VideoWriter writer(video_, cv::CAP_OPENCV_MJPEG,
                           cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, cv::Size(640, 480));
    ASSERT_TRUE(writer.isOpened());
    for (int k = 0; k < 4; ++k) {
      writer.write(
          renderer.render(perception_test::three_object_scene(), static_cast<std::uint64_t>(k)));
    }
    writer.release();
    // Recorded sequences 10, 11, 13, 14: exposure 12 was dropped while recording.
    std::ofstream(stamps_) << "# sequence capture_ns\n10 7000000000\n11 7033333333\n"
                              "13 7100000000\n14 7133333333\n";
  }
  void TearDown() override {
    std::remove(video_.c_str());
    std::remove(stamps_.c_str());
  }
  std::string video_;
  std::string stamps_;
};

TEST_F(VideoFileTest, FramesCarryTheSidecarStampsAndItsGapsAsDrops) {
  lockfree::ManualClock clock;
  VideoFileSource source(video_, clock, VideoFileOptions{stamps_, false});
  const std::uint64_t sequences[] = {10, 11, 13, 14};
  const std::int64_t stamps[] = {7'000'000'000, 7'033'333'333, 7'100'000'000, 7'133'333'333};
  const std::uint64_t dropped[] = {0, 0, 1, 1};
  for (int k = 0; k < 4; ++k) {
    const auto r = source.next(kSecondNs);
    ASSERT_EQ(r.status, FrameStatus::kFrame) << r.error;
    EXPECT_EQ(r.frame.sequence, sequences[k]);
    EXPECT_EQ(r.frame.capture_ns, stamps[k]);
    EXPECT_EQ(r.frame.dropped, dropped[k]);
    EXPECT_EQ(r.frame.image.size(), cv::Size(640, 480));
  }
  EXPECT_EQ(source.next(kSecondNs).status, FrameStatus::kEnd);
  EXPECT_EQ(source.next(kSecondNs).status, FrameStatus::kEnd);
}

TEST_F(VideoFileTest, DecodedFramesStillGivePoses) {
  lockfree::ManualClock clock;
  VideoFileSource source(video_, clock);
  const auto r = source.next(kSecondNs);
  ASSERT_EQ(r.status, FrameStatus::kFrame);
  const auto camera = perception_test::shipped_camera();
  const auto truth = perception_test::three_object_scene();
  hal::perception::MarkerPerception perception(
      {}, camera.table_markers,
      hal::perception::calibration_from_camera(
          hal::camera::PinholeCamera::from_mount(camera.intrinsics, camera.mount)),
      hal::perception::registry_from_scene(truth));
  const auto observed = perception.observe(r.frame);
  ASSERT_TRUE(observed.trustworthy());
  for (std::size_t k = 0; k < truth.objects.size(); ++k) {
    EXPECT_LT(std::hypot(observed.scene.objects[k].x - truth.objects[k].x,
                         observed.scene.objects[k].y - truth.objects[k].y),
              0.003);
  }
}

TEST_F(VideoFileTest, PacedPlaybackWaitsOnTheClock) {
  lockfree::ManualClock clock(kSecondNs);
  VideoFileSource source(video_, clock, VideoFileOptions{stamps_, true});
  ASSERT_EQ(source.next(kSecondNs).status, FrameStatus::kFrame);
  EXPECT_EQ(clock.now_ns(), kSecondNs);
  // The second frame is due 33.3 ms after the first: a 10 ms timeout expires, then it comes.
  EXPECT_EQ(source.next(10'000'000).status, FrameStatus::kTimeout);
  const auto second = source.next(kSecondNs);
  ASSERT_EQ(second.status, FrameStatus::kFrame);
  EXPECT_EQ(second.frame.sequence, 11u);
  EXPECT_EQ(clock.now_ns(), kSecondNs + 33'333'333);
}

TEST_F(VideoFileTest, SidecarWithMoreFramesThanStampsOrBadLinesIsAnError) {
  lockfree::ManualClock clock;
  std::ofstream(stamps_) << "10 7000000000\n11 7033333333\n";
  VideoFileSource short_sidecar(video_, clock, VideoFileOptions{stamps_, false});
  EXPECT_EQ(short_sidecar.next(kSecondNs).status, FrameStatus::kFrame);
  EXPECT_EQ(short_sidecar.next(kSecondNs).status, FrameStatus::kFrame);
  const auto third = short_sidecar.next(kSecondNs);
  EXPECT_EQ(third.status, FrameStatus::kError);
  EXPECT_NE(third.error.find("2 stamps"), std::string::npos) << third.error;

  std::ofstream(stamps_) << "10 7000000000\nten 7033333333\n";
  try {
    VideoFileSource bad(video_, clock, VideoFileOptions{stamps_, false});
    ADD_FAILURE() << "a malformed sidecar was accepted";
  } catch (const CameraError& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
  }
  std::ofstream(stamps_) << "10 7000000000\n9 7033333333\n";
  EXPECT_THROW(VideoFileSource(video_, clock, VideoFileOptions{stamps_, false}), CameraError);
}

TEST(VideoFileSource, MissingOrUndecodableFileNamesThePath) {
  lockfree::ManualClock clock;
  const std::string missing = ::testing::TempDir() + "/no_such_video.avi";
  try {
    VideoFileSource source(missing, clock);
    ADD_FAILURE() << "opened a missing file";
  } catch (const CameraError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string text = ::testing::TempDir() + "/not_a_video.avi";
  std::ofstream(text) << "not a video\n";
  EXPECT_THROW(VideoFileSource(text, clock), CameraError);
  std::remove(text.c_str());
}

TEST(V4l2FrameSource, MissingDeviceIsAClearError) {
  lockfree::ManualClock clock;
  try {
    hal::camera::V4l2FrameSource source("/dev/video-missing-7", perception_test::shipped_camera(),
                                        clock);
    ADD_FAILURE() << "opened a missing device";
  } catch (const CameraError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("/dev/video-missing-7"), std::string::npos) << message;
    EXPECT_NE(message.find("V4L2"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace rhp
