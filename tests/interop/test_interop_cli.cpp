// The `rhp` subcommands of interoperability as a user runs them: `rhp can-log check` on the
// candump-format fixtures (exit codes, the text and JSON reports), `rhp session export --mcap`
// on a recorded session with a torn tail, and `rhp session export-video` still working beside it.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "rhp/lockfree/clock.h"
#include "rhp/recording/format.h"
#include "rhp/recording/session_recorder.h"
#include "session_test_support.h"

namespace {

using namespace rhp::recording;
using rhp::recording::testing::read_bytes;
using rhp::recording::testing::TempSessionDir;
using rhp::recording::testing::write_bytes;

const std::string kData = RHP_TEST_DATA_DIR;

struct CommandResult {
  int exit_code = -1;
  std::string output;  ///< stdout and stderr
};

CommandResult run(const std::string& arguments) {
  CommandResult result;
  const std::string command = std::string(RHP_BIN) + " " + arguments + " 2>&1";
  std::FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) {
    ADD_FAILURE() << "cannot run " << command;
    return result;
  }
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) result.output.append(buffer, n);
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

TEST(InteropCli, CanLogCheckReportsAndRefusesNamingTheLine) {
  const CommandResult good = run("can-log check " + kData + "/candump_l_two_interfaces.log");
  EXPECT_EQ(good.exit_code, 0) << good.output;
  EXPECT_NE(good.output.find("can0: 6 frames (classic 3, extended 0, rtr 2, fd 0, error 1)"),
            std::string::npos)
      << good.output;
  EXPECT_NE(good.output.find("go backwards 1 times"), std::string::npos) << good.output;

  const CommandResult json = run("can-log check --json " + kData + "/candump_L_x_any.log");
  ASSERT_EQ(json.exit_code, 0) << json.output;
  const nlohmann::json report = nlohmann::json::parse(json.output);
  EXPECT_EQ(report.at("frames"), 5);
  EXPECT_EQ(report.at("interfaces").at("can0").at("transmitted"), 2);
  EXPECT_EQ(report.at("interfaces").at("vcan10").at("fd"), 1);
  EXPECT_TRUE(report.at("error").is_null());

  const CommandResult bad = run("can-log check " + kData + "/bad_raw_dlc.log");
  EXPECT_EQ(bad.exit_code, 1) << bad.output;
  EXPECT_NE(bad.output.find("bad_raw_dlc.log:2: "), std::string::npos) << bad.output;
}

TEST(InteropCli, SessionExportListsWhatATornTailLostAndExportVideoStillWorks) {
  TempSessionDir dir;
  rhp::lockfree::ManualClock clock(3 * rhp::lockfree::kNsPerSecond);
  {
    RecorderOptions o;
    o.directory = dir.path();
    o.info.software_version = "test";
    o.clock = &clock;
    o.flush_period_ms = 5;
    SessionRecorder recorder(o);
    SessionRecorder::Producer& camera = recorder.add_producer({"camera", 16384, 16});
    for (int i = 0; i < 4; ++i) {
      cv::Mat image(24, 32, CV_8UC3, cv::Scalar(40 * i, 80, 120));
      std::vector<unsigned char> jpeg;
      ASSERT_TRUE(cv::imencode(".jpg", image, jpeg));
      const CameraFrameHeader header{static_cast<std::uint64_t>(i), clock.now_ns(), 32, 24};
      ASSERT_TRUE(
          camera.try_record_camera(kCameraJpegType, header, std::string(jpeg.begin(), jpeg.end())));
      clock.advance(33'000'000);
    }
    recorder.stop();
  }
  const std::string camera = read_bytes(dir.file("camera.rec"));
  write_bytes(dir.file("camera.rec"), camera.substr(0, camera.size() - 3));

  const std::string mcap = dir.path() + "/../out.mcap";
  const CommandResult exported = run("session export " + dir.path() + " --mcap " + mcap);
  EXPECT_EQ(exported.exit_code, 0) << exported.output;
  EXPECT_NE(exported.output.find("/camera: 3 messages"), std::string::npos) << exported.output;
  EXPECT_NE(exported.output.find("lost: " + dir.file("camera.rec") + ": offset "),
            std::string::npos)
      << exported.output;
  EXPECT_TRUE(std::filesystem::exists(mcap));

  const std::string video = dir.path() + "/../out.avi";
  const CommandResult exported_video = run("session export-video " + dir.path() + " " + video);
  EXPECT_EQ(exported_video.exit_code, 0) << exported_video.output;
  EXPECT_NE(exported_video.output.find("wrote 3 frames"), std::string::npos)
      << exported_video.output;

  const CommandResult missing = run("session export " + dir.path() + "/nothing --mcap " + mcap);
  EXPECT_EQ(missing.exit_code, 1) << missing.output;
  EXPECT_NE(missing.output.find("nothing/manifest.json"), std::string::npos) << missing.output;
}

}  // namespace
