// The producer side of the session recorder, the part the control thread pays for: handing one
// telemetry-sized record over (stamp, in-flight flag, copy into a slot) against the baseline of
// pushing the same bytes through the plain SPSC queue (rhp/lockfree/spsc_queue.h), side by side
// in one run. The writer thread drains to a real session directory meanwhile; every 4096
// records the benchmark waits (untimed) for a flush so that the ring never fills (a refused
// record would be cheaper and flatter the figure).
//
//   build/bin/bench_recording --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <stdlib.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>

#include "rhp/lockfree/spsc_queue.h"
#include "rhp/recording/session_recorder.h"

namespace {

using namespace rhp::recording;

constexpr int kBatch = 4096;

/// A representative telemetry record (about 300 bytes of JSON, as rt-bench writes per cycle).
std::string telemetry_payload() {
  char text[640];
  const int n = std::snprintf(
      text, sizeof text,
      "{\"cycle\":123456,\"deadline_ns\":24251477331688,\"wake_ns\":24251477470760,"
      "\"wake_latency_ns\":139072,\"skipped_before\":0,\"master\":\"operational\","
      "\"all_enabled\":true,\"motion_active\":true,\"setpoint\":[-1.265591,2.132244,-1.863317,"
      "0.050000,0.080000],\"measured\":[-1.266144,2.135600,-1.868483,0.050000,0.080000]}");
  return std::string(text, static_cast<std::size_t>(n));
}

struct Slot {
  std::array<char, 512> bytes{};  // the payload (~330 bytes) fits; a whole-slot copy
  std::uint32_t length = 0;
};

void BM_SpscQueuePushPop(benchmark::State& state) {
  const std::string payload = telemetry_payload();
  auto queue = std::make_unique<rhp::lockfree::SpscQueue<Slot, 8192>>();
  Slot slot;
  std::memcpy(slot.bytes.data(), payload.data(), payload.size());
  slot.length = static_cast<std::uint32_t>(payload.size());
  Slot out;
  int in_batch = 0;
  for (auto _ : state) {
    // The baseline pays one copy of the slot in (as try_record does) ...
    benchmark::DoNotOptimize(queue->try_push(slot));
    if (++in_batch == kBatch) {
      // ... and, untimed, the consumer's pops (the recorder's writer does them on its thread).
      state.PauseTiming();
      while (queue->try_pop(out)) {
      }
      in_batch = 0;
      state.ResumeTiming();
    }
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_RecorderTryRecord(benchmark::State& state) {
  const std::string payload = telemetry_payload();
  std::string pattern = std::filesystem::temp_directory_path().string() + "/rhp_bench_XXXXXX";
  if (mkdtemp(pattern.data()) == nullptr) {
    state.SkipWithError("mkdtemp failed");
    return;
  }
  std::uint64_t dropped = 0;
  {
    RecorderOptions options;
    options.directory = pattern + "/session";
    options.sync_period_ms = 0;
    SessionRecorder recorder(options);
    SessionRecorder::Producer& producer = recorder.add_producer({"control", 640, 8192});
    int in_batch = 0;
    for (auto _ : state) {
      benchmark::DoNotOptimize(
          producer.try_record(Stream::kTelemetry, kTelemetryCycleType, payload));
      if (++in_batch == kBatch) {
        state.PauseTiming();
        recorder.flush();
        in_batch = 0;
        state.ResumeTiming();
      }
    }
    dropped = producer.dropped();
  }
  std::filesystem::remove_all(pattern);
  state.counters["dropped"] = static_cast<double>(dropped);
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK(BM_SpscQueuePushPop);
BENCHMARK(BM_RecorderTryRecord);

}  // namespace

BENCHMARK_MAIN();
