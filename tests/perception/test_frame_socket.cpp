// Frames over the local socket transport: pixels and stamps arrive intact, a slow reader gets the
// newest frame with the replaced ones counted as dropped, timeouts and the server going away.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "rhp/hal/camera/frame_socket.h"

namespace rhp {
namespace {

using hal::camera::CameraError;
using hal::camera::Frame;
using hal::camera::FrameServer;
using hal::camera::FrameStatus;
using hal::camera::SocketFrameSource;

constexpr std::int64_t kSecondNs = 1'000'000'000;

std::string socket_path() {
  return ::testing::TempDir() + "/frames_" +
         ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".sock";
}

Frame frame_with(int rows, int cols, std::uint64_t sequence) {
  Frame f;
  f.image = cv::Mat(rows, cols, CV_8UC3);
  cv::randu(f.image, 0, 256);
  f.capture_ns = 1'000 + static_cast<std::int64_t>(sequence) * 33'000'000;
  f.sequence = sequence;
  f.dropped = 0;
  return f;
}

void wait_for_client(const FrameServer& server) {
  for (int k = 0; k < 2000 && server.clients() == 0; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_EQ(server.clients(), 1u);
}

TEST(FrameSocket, PixelsAndStampsArriveIntact) {
  FrameServer server(socket_path());
  SocketFrameSource source(server.path());
  wait_for_client(server);
  EXPECT_EQ(source.next(10'000'000).status, FrameStatus::kTimeout);  // nothing published yet
  Frame sent = frame_with(480, 640, 7);
  sent.dropped = 3;
  server.publish(sent);
  const auto got = source.next(kSecondNs);
  ASSERT_EQ(got.status, FrameStatus::kFrame) << got.error;
  EXPECT_EQ(got.frame.sequence, 7u);
  EXPECT_EQ(got.frame.capture_ns, sent.capture_ns);
  EXPECT_EQ(got.frame.dropped, 3u);
  ASSERT_EQ(got.frame.image.size(), sent.image.size());
  EXPECT_EQ(cv::norm(got.frame.image, sent.image, cv::NORM_INF), 0.0);
}

TEST(FrameSocket, SlowReaderGetsTheNewestFrameAndCountsTheReplacedOnes) {
  FrameServer server(socket_path());
  SocketFrameSource source(server.path());
  wait_for_client(server);
  // 12 MB frames: far more than a socket buffer, so the sender is busy while more are published.
  constexpr int kPublished = 6;
  for (int k = 0; k < kPublished; ++k)
    server.publish(frame_with(2000, 2000, static_cast<std::uint64_t>(k)));
  std::uint64_t last_sequence = 0;
  std::uint64_t last_dropped = 0;
  int received = 0;
  while (last_sequence + 1 < kPublished || received == 0) {
    const auto got = source.next(5 * kSecondNs);
    ASSERT_EQ(got.status, FrameStatus::kFrame) << got.error;
    ++received;
    // Every frame not delivered is counted: delivered + dropped = frames up to this one.
    EXPECT_EQ(got.frame.dropped + static_cast<std::uint64_t>(received), got.frame.sequence + 1);
    last_sequence = got.frame.sequence;
    last_dropped = got.frame.dropped;
  }
  EXPECT_EQ(last_sequence, static_cast<std::uint64_t>(kPublished - 1));  // the newest arrives
  EXPECT_LT(received, kPublished);  // and some were replaced on the way
  EXPECT_GT(last_dropped, 0u);
}

TEST(FrameSocket, ServerGoingAwayEndsTheSource) {
  auto server = std::make_unique<FrameServer>(socket_path());
  SocketFrameSource source(server->path());
  wait_for_client(*server);
  server.reset();
  EXPECT_EQ(source.next(kSecondNs).status, FrameStatus::kEnd);
  EXPECT_EQ(source.next(kSecondNs).status, FrameStatus::kEnd);
}

TEST(FrameSocket, FramesCrossFromAnotherProcess) {
  const std::string path = socket_path();
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // The serving process: three frames 20 ms apart once a client is there, then exit.
    int code = 1;
    {
      FrameServer server(path);
      for (int k = 0; k < 2000 && server.clients() == 0; ++k) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      if (server.clients() == 1) {
        for (std::uint64_t k = 0; k < 3; ++k) {
          server.publish(frame_with(120, 160, k));
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        code = 0;
      }
    }
    ::_exit(code);
  }
  std::unique_ptr<SocketFrameSource> source;
  for (int k = 0; k < 2000 && !source; ++k) {
    try {
      source = std::make_unique<SocketFrameSource>(path);
    } catch (const CameraError&) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  ASSERT_TRUE(source) << "the serving process never listened on " << path;
  for (std::uint64_t k = 0; k < 3; ++k) {
    const auto got = source->next(5 * kSecondNs);
    ASSERT_EQ(got.status, FrameStatus::kFrame) << got.error;
    EXPECT_EQ(got.frame.sequence, k);
    EXPECT_EQ(got.frame.dropped, 0u);
    EXPECT_EQ(got.frame.image.size(), cv::Size(160, 120));
  }
  EXPECT_EQ(source->next(5 * kSecondNs).status, FrameStatus::kEnd);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

TEST(FrameSocket, NoServerIsAClearError) {
  try {
    SocketFrameSource source(socket_path());
    ADD_FAILURE() << "connected to nothing";
  } catch (const CameraError& e) {
    EXPECT_NE(std::string(e.what()).find(socket_path()), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rhp
