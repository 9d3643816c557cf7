// The loop on its own thread with the real clock. No wall-time assertions: an injected slow cycle
// (sleeping at least 3.5 periods) must show up as >= 3 skipped periods, and the grid accounting
// must hold exactly whatever the machine's load.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "rhp/lockfree/clock.h"
#include "rhp/rt/control_loop.h"

namespace rhp::rt {
namespace {

class SlowOnce : public ControlCycle {
 public:
  CycleStatus on_cycle(const CycleContext& c) noexcept override {
    if (c.cycle == 20) {
      const std::int64_t until = lockfree::monotonic_now_ns() + c.period_ns * 7 / 2;
      lockfree::MonotonicClock clock;
      clock.sleep_until_ns(until);  // at least 3.5 periods, longer under load
    }
    last_period_index.store(c.period_index, std::memory_order_relaxed);
    cycles.fetch_add(1, std::memory_order_relaxed);
    return CycleStatus::kContinue;
  }
  std::atomic<std::uint64_t> last_period_index{0};
  std::atomic<std::uint64_t> cycles{0};
};

TEST(LoopThread, InjectedSlowCycleIsCountedInSkippedPeriods) {
  SlowOnce cycle;
  LoopConfig cfg;
  cfg.rate_hz = 1000.0;
  cfg.max_cycles = 100;
  cfg.rt.policy = RtPolicy::kWarn;  // SCHED_FIFO if permitted, else continue
  cfg.rt.lock_memory = false;
  ControlLoop loop(cfg, cycle);
  loop.start();
  loop.join();
  const LoopStats& s = loop.stats();
  EXPECT_EQ(s.cycles, 100U);
  EXPECT_GE(s.overruns, 1U);
  EXPECT_GE(s.periods_skipped, 3U);
  EXPECT_EQ(cycle.last_period_index.load(), s.cycles + s.periods_skipped);
  std::uint64_t burst_sum = 0;
  std::uint64_t burst_events = 0;
  for (int k = 1; k < LoopStats::kBurstBins; ++k) {
    burst_events += s.skip_bursts[k];
    burst_sum += s.skip_bursts[k] * static_cast<std::uint64_t>(k);
  }
  EXPECT_EQ(burst_events, s.overruns);
  if (s.max_skip_burst < LoopStats::kBurstBins - 1) {
    EXPECT_EQ(burst_sum, s.periods_skipped);
  }
  EXPECT_EQ(s.wake_latency.count(), 100U);
  EXPECT_GT(s.thread_cpu_ns, 0);
}

TEST(LoopThread, RequestStopFromAnotherThreadEndsTheLoop) {
  SlowOnce cycle;
  LoopConfig cfg;
  cfg.rate_hz = 500.0;
  cfg.rt.policy = RtPolicy::kOff;
  ControlLoop loop(cfg, cycle);
  loop.start();
  while (cycle.cycles.load(std::memory_order_relaxed) < 30) {
    std::this_thread::yield();
  }
  loop.request_stop();
  loop.join();
  EXPECT_EQ(loop.stats().stop_reason, StopReason::kRequested);
  EXPECT_GE(loop.stats().cycles, 30U);
}

}  // namespace
}  // namespace rhp::rt
