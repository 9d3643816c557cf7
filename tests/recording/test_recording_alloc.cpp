// Proof that handing records over does not allocate: this binary replaces the global operator
// new with a counting version, switched on for the producer thread around its try_record calls
// (accepted, refused because the ring is full, refused because the payload is too large), while
// the writer thread drains and writes.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>

#include "counting_allocator.h"
#include "rhp/recording/session_reader.h"
#include "rhp/recording/session_recorder.h"
#include "session_test_support.h"

namespace {

using namespace rhp::recording;

TEST(SessionRecorderAlloc, HandingRecordsOverNeverAllocates) {
  rhp::recording::testing::TempSessionDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  o.flush_period_ms = 1;
  SessionRecorder recorder(o);
  SessionRecorder::Producer& producer = recorder.add_producer({"control", 256, 16});
  const std::string too_large(300, 'x');
  std::uint64_t accepted = 0;
  char text[128];
  t_counting = true;
  for (int i = 0; i < 20000; ++i) {
    const int n = std::snprintf(text, sizeof text, "{\"cycle\":%d}", i);
    accepted += producer.try_record(Stream::kTelemetry, kTelemetryCycleType,
                                    std::string_view(text, static_cast<std::size_t>(n)));
    if (i % 1000 == 0) {
      (void)producer.try_record(Stream::kEvents, kEventType, too_large);
      (void)producer.try_record_camera(kCameraJpegType, {1, 2, 3, 4}, "jpeg");
    }
  }
  t_counting = false;
  EXPECT_EQ(g_allocations.load(), 0u);
  EXPECT_GT(accepted, 0u);
  EXPECT_GT(producer.dropped(), 0u);  // the oversize ones at least: the refusal path ran too
  recorder.stop();
  EXPECT_TRUE(check_session(dir.path()).ok());
}

}  // namespace
