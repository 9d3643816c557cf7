// Crash safety: a child process records at a high rate on several threads and reports, after
// each writer drain it observes, how many records of each stream are already written; the test
// SIGKILLs it mid-stream. The checker must accept the session (at most the last partial record
// of each stream lost), and every record counted as written before the kill must be present,
// intact and in order.
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "rhp/recording/session_reader.h"
#include "rhp/recording/session_recorder.h"
#include "session_test_support.h"

namespace {

using namespace rhp::recording;
using rhp::recording::testing::TempSessionDir;

constexpr Stream kCrashStreams[] = {Stream::kTelemetry, Stream::kScene, Stream::kCamera};

/// Hands records of `stream` over as fast as the ring takes them: payload sequence numbers are
/// contiguous (a refused record is retried, not skipped).
void produce(SessionRecorder::Producer& producer, Stream stream) {
  const std::string padding(stream == Stream::kScene ? 1500 : 40, 'x');
  const std::string image(30000, '\xAB');
  char text[2048];
  for (std::uint64_t seq = 0;; ++seq) {
    bool accepted = false;
    while (!accepted) {
      if (stream == Stream::kCamera) {
        accepted = producer.try_record_camera(kCameraJpegType, {seq, 0, 64, 48}, image);
      } else {
        const int n = std::snprintf(text, sizeof text, "{\"seq\":%llu,\"pad\":\"%s\"}",
                                    static_cast<unsigned long long>(seq), padding.c_str());
        accepted = producer.try_record(stream, 1, std::string_view(text, n));
      }
      if (!accepted) std::this_thread::yield();
    }
    // Far above the real rates (telemetry 250 Hz, scene and camera 30 Hz), but bounded so that
    // the test writes tens of MB, not a disk's bandwidth.
    std::this_thread::sleep_for(std::chrono::microseconds(stream == Stream::kTelemetry ? 20
                                                          : stream == Stream::kScene   ? 200
                                                                                       : 1000));
  }
}

[[noreturn]] void run_child(const std::string& directory, int report_fd) {
  alarm(30);  // never outlive a failed parent
  RecorderOptions o;
  o.directory = directory;
  o.flush_period_ms = 2;
  o.sync_period_ms = 0;  // SIGKILL, not power loss: what write() handed over is what counts
  SessionRecorder recorder(o);
  std::vector<std::thread> threads;
  for (const Stream stream : kCrashStreams) {
    SessionRecorder::Producer& producer = recorder.add_producer(
        {to_string(stream), stream == Stream::kCamera ? std::size_t{32768} : std::size_t{2048},
         256});
    threads.emplace_back([&producer, stream] { produce(producer, stream); });
  }
  // The reporter: written counts, read after the writer's write(2) calls returned.
  while (true) {
    char line[128];
    const int n =
        std::snprintf(line, sizeof line, "%llu %llu %llu\n",
                      static_cast<unsigned long long>(recorder.records_written(kCrashStreams[0])),
                      static_cast<unsigned long long>(recorder.records_written(kCrashStreams[1])),
                      static_cast<unsigned long long>(recorder.records_written(kCrashStreams[2])));
    if (write(report_fd, line, static_cast<std::size_t>(n)) != n) _exit(2);
    std::this_thread::sleep_for(std::chrono::milliseconds(3));
  }
}

TEST(SessionCrash, SigkilledRecorderLeavesASoundSessionWithEverythingFlushed) {
  TempSessionDir dir;
  int pipe_fds[2];
  ASSERT_EQ(pipe(pipe_fds), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(pipe_fds[0]);
    run_child(dir.path(), pipe_fds[1]);
  }
  close(pipe_fds[1]);

  // Read progress reports, keeping the last complete one, until every stream has records on
  // disk and then for 200 ms more (mid-stream); the child's start-up time varies (sanitizers).
  std::array<std::uint64_t, 3> reported{};
  std::string pending;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  auto until = give_up;
  while (std::chrono::steady_clock::now() < until) {
    if (until == give_up && reported[0] >= 20 && reported[1] >= 20 && reported[2] >= 20) {
      until = std::chrono::steady_clock::now() + std::chrono::milliseconds(200);
    }
    pollfd p{pipe_fds[0], POLLIN, 0};
    if (poll(&p, 1, 50) <= 0) continue;
    char buffer[4096];
    const ssize_t n = read(pipe_fds[0], buffer, sizeof buffer);
    if (n <= 0) break;
    pending.append(buffer, static_cast<std::size_t>(n));
    std::size_t newline;
    while ((newline = pending.find('\n')) != std::string::npos) {
      unsigned long long a = 0, b = 0, c = 0;
      if (std::sscanf(pending.c_str(), "%llu %llu %llu", &a, &b, &c) == 3) reported = {a, b, c};
      pending.erase(0, newline + 1);
    }
  }
  ASSERT_EQ(kill(child, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  close(pipe_fds[0]);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
      << "the child ended by itself: status " << status;
  for (const std::uint64_t count : reported) EXPECT_GT(count, 0u) << "the child recorded nothing";

  const SessionReport report = check_session(dir.path());
  ASSERT_TRUE(report.ok()) << format_report(report);
  std::cout << format_report(report);  // what the checker says of a killed session
  EXPECT_FALSE(report.closed_cleanly);
  for (std::size_t s = 0; s < 3; ++s) {
    const Stream stream = kCrashStreams[s];
    StreamReader reader(dir.path() + "/" + stream_file_name(stream));
    Record record;
    std::uint64_t expected_seq = 0;
    ReadResult result;
    while ((result = reader.next(record)) == ReadResult::kRecord) {
      std::uint64_t seq = 0;
      if (stream == Stream::kCamera) {
        CameraFrameHeader header;
        ASSERT_TRUE(decode_camera_header(record.payload, header));
        seq = header.sequence;
        EXPECT_EQ(record.payload.size(), kCameraHeaderBytes + 30000);
      } else {
        seq = nlohmann::json::parse(record.payload)["seq"].get<std::uint64_t>();
      }
      ASSERT_EQ(seq, expected_seq) << to_string(stream) << " at offset " << record.offset;
      ++expected_seq;
    }
    // At most the last partial record lost: the reader ends cleanly or on a torn tail.
    EXPECT_TRUE(result == ReadResult::kEnd || result == ReadResult::kTornTail) << reader.problem();
    EXPECT_GE(expected_seq, reported[s]) << to_string(stream) << ": records written before the "
                                         << "kill are missing";
  }
}

}  // namespace
