// Several producer threads against the recorder's writer thread (run under TSan too): stamps
// never decrease within a stream across producers, every record handed over is written or
// counted dropped, and flush() covers everything handed over before it.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <map>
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

TEST(SessionRecorderThreads, ProducersOnManyThreadsGiveOrderedCompleteStreams) {
  TempSessionDir dir;
  constexpr int kProducers = 4;
  constexpr int kPerProducer = 20000;
  std::uint64_t dropped[kProducers] = {};
  std::uint64_t accepted[kProducers] = {};
  {
    RecorderOptions o;
    o.directory = dir.path();
    o.flush_period_ms = 1;  // many drains while the producers push
    o.sync_period_ms = 0;
    SessionRecorder recorder(o);
    std::vector<SessionRecorder::Producer*> producers;
    for (int p = 0; p < kProducers; ++p) {
      // Small rings: some records are dropped, which must be counted exactly.
      producers.push_back(&recorder.add_producer({"p" + std::to_string(p), 128, 256}));
    }
    std::atomic<bool> go{false};
    std::vector<std::thread> threads;
    for (int p = 0; p < kProducers; ++p) {
      threads.emplace_back([&, p] {
        while (!go.load()) std::this_thread::yield();
        char payload[96];
        for (int i = 0; i < kPerProducer; ++i) {
          // Every producer writes into the shared telemetry stream and its own stream.
          const Stream stream = i % 2 == 0 ? Stream::kTelemetry : kAllStreams[p];
          const int n = std::snprintf(payload, sizeof payload, "{\"p\":%d,\"i\":%d}", p, i);
          if (producers[p]->try_record(stream, 1, std::string_view(payload, n))) ++accepted[p];
          if (i % 64 == 0) std::this_thread::yield();
        }
      });
    }
    go.store(true);
    for (std::thread& t : threads) t.join();
    recorder.flush();
    std::uint64_t written = 0;
    for (const Stream stream : kAllStreams) {
      if (stream != Stream::kEvents) written += recorder.records_written(stream);
    }
    std::uint64_t total_accepted = 0;
    for (int p = 0; p < kProducers; ++p) {
      dropped[p] = producers[p]->dropped();
      total_accepted += accepted[p];
      EXPECT_EQ(accepted[p] + dropped[p], static_cast<std::uint64_t>(kPerProducer));
    }
    // Events (stream index 4) also carries producer p4's records: none here (kProducers == 4).
    EXPECT_EQ(written, total_accepted);
    recorder.stop();
    EXPECT_TRUE(recorder.status().ok) << recorder.status().error;
  }
  const SessionReport report = check_session(dir.path());
  ASSERT_TRUE(report.ok()) << format_report(report);  // includes stamps never decreasing
  EXPECT_TRUE(report.closed_cleanly);
  std::uint64_t total_dropped = 0;
  for (const std::uint64_t d : dropped) total_dropped += d;
  EXPECT_EQ(report.records_dropped, total_dropped);

  // Per producer, the records appear in hand-over order, each exactly once.
  std::map<int, int> last_index;
  std::map<int, std::uint64_t> count;
  for (const Stream stream :
       {Stream::kScene, Stream::kDecision, Stream::kTelemetry, Stream::kCommand}) {
    StreamReader reader(dir.path() + "/" + stream_file_name(stream));
    Record record;
    std::map<int, int> last_in_stream;
    while (reader.next(record) == ReadResult::kRecord) {
      const nlohmann::json j = nlohmann::json::parse(record.payload);
      const int p = j["p"].get<int>();
      const int i = j["i"].get<int>();
      const auto it = last_in_stream.find(p);
      if (it != last_in_stream.end()) {
        EXPECT_GT(i, it->second) << "producer " << p;
      }
      last_in_stream[p] = i;
      ++count[p];
    }
    EXPECT_EQ(reader.next(record), ReadResult::kEnd);
  }
  for (int p = 0; p < kProducers; ++p) EXPECT_EQ(count[p], accepted[p]) << "producer " << p;
}

TEST(SessionRecorderThreads, FlushCoversEverythingHandedOverBefore) {
  TempSessionDir dir;
  RecorderOptions o;
  o.directory = dir.path();
  o.flush_period_ms = 1000;  // only flush() makes the writer drain within the test
  SessionRecorder recorder(o);
  SessionRecorder::Producer& a = recorder.add_producer({"a", 64, 1024});
  std::thread other([&] {
    SessionRecorder::Producer& b = recorder.add_producer({"b", 64, 1024});
    for (int i = 0; i < 100; ++i) ASSERT_TRUE(b.try_record(Stream::kCommand, 1, "{}"));
  });
  other.join();
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(a.try_record(Stream::kCommand, 1, "{}"));
  recorder.flush();
  EXPECT_EQ(recorder.records_written(Stream::kCommand), 200u);
}

}  // namespace
