// Loop timing on virtual time: deadline grid, overrun policy (skip whole periods, count, no burst
// catch-up), statistics, stop reasons.
#include <gtest/gtest.h>

#include <vector>

#include "fake_clock.h"
#include "rhp/rt/control_loop.h"

namespace rhp::rt {
namespace {

using testing::FakeClock;

LoopConfig config(double rate, std::uint64_t cycles) {
  LoopConfig c;
  c.rate_hz = rate;
  c.max_cycles = cycles;
  c.rt.policy = RtPolicy::kOff;
  return c;
}

// Records every context; cycle `slow_cycle` takes `slow_ns` of virtual time, others `work_ns`.
class Recorder : public ControlCycle {
 public:
  Recorder(FakeClock& clock, std::int64_t work_ns) : clock_(clock), work_ns_(work_ns) {
    contexts.reserve(1000);
  }
  CycleStatus on_cycle(const CycleContext& c) noexcept override {
    contexts.push_back(c);
    clock_.advance(c.cycle == slow_cycle ? slow_ns : work_ns_);
    return c.cycle == finish_at  ? CycleStatus::kFinished
           : c.cycle == fault_at ? CycleStatus::kFault
                                 : CycleStatus::kContinue;
  }
  void on_start() override { started = true; }
  void on_stop(StopReason r) noexcept override { stop = r; }

  std::vector<CycleContext> contexts;
  std::uint64_t slow_cycle = UINT64_MAX;
  std::int64_t slow_ns = 0;
  std::uint64_t finish_at = UINT64_MAX;
  std::uint64_t fault_at = UINT64_MAX;
  bool started = false;
  StopReason stop = StopReason::kNotStopped;

 private:
  FakeClock& clock_;
  std::int64_t work_ns_;
};

TEST(ControlLoop, DeadlinesLieOnAFixedGridDespiteLateWakeUps) {
  FakeClock clock;
  clock.set_wake_latency(150'000);  // 150 us late every time
  Recorder rec(clock, 500'000);
  ControlLoop loop(config(250.0, 100), rec, clock);
  const LoopStats& s = loop.run();
  ASSERT_EQ(rec.contexts.size(), 100U);
  const std::int64_t t0 = rec.contexts[0].deadline_ns - 4'000'000;
  for (std::size_t k = 0; k < rec.contexts.size(); ++k) {
    EXPECT_EQ(rec.contexts[k].deadline_ns, t0 + static_cast<std::int64_t>(k + 1) * 4'000'000);
    EXPECT_EQ(rec.contexts[k].wake_ns - rec.contexts[k].deadline_ns, 150'000);
    EXPECT_EQ(rec.contexts[k].period_index, k + 1);
  }
  EXPECT_EQ(s.overruns, 0U);
  EXPECT_EQ(s.periods_skipped, 0U);
  EXPECT_EQ(s.wake_latency.min_ns(), 150'000);
  EXPECT_EQ(s.wake_latency.max_ns(), 150'000);
  EXPECT_EQ(s.compute.max_ns(), 500'000);
  EXPECT_EQ(s.stop_reason, StopReason::kMaxCycles);
  EXPECT_TRUE(rec.started);
  EXPECT_EQ(rec.stop, StopReason::kMaxCycles);
}

TEST(ControlLoop, SlowCycleSkipsWholePeriodsWithoutBurstCatchUp) {
  FakeClock clock;
  Recorder rec(clock, 100'000);
  rec.slow_cycle = 10;
  rec.slow_ns = 3'500'000;  // 3.5 periods at 1 kHz
  ControlLoop loop(config(1000.0, 50), rec, clock);
  const LoopStats& s = loop.run();
  EXPECT_EQ(s.overruns, 1U);
  EXPECT_EQ(s.periods_skipped, 3U) << "deadlines k+1, k+2, k+3 passed during the slow cycle";
  EXPECT_EQ(s.max_skip_burst, 3U);
  EXPECT_EQ(s.skip_bursts[3], 1U);
  const CycleContext& after = rec.contexts[11];
  EXPECT_EQ(after.skipped_before, 3U);
  EXPECT_EQ(after.period_index, rec.contexts[10].period_index + 4);
  EXPECT_EQ(after.deadline_ns - rec.contexts[10].deadline_ns, 4 * 1'000'000);
  // No burst: every cycle after the overrun starts one full period after the previous one.
  for (std::size_t k = 12; k < rec.contexts.size(); ++k) {
    EXPECT_EQ(rec.contexts[k].wake_ns - rec.contexts[k - 1].wake_ns, 1'000'000) << k;
    EXPECT_EQ(rec.contexts[k].skipped_before, 0U);
  }
  // Accounting invariant: grid index of the last cycle = cycles run + periods skipped.
  EXPECT_EQ(rec.contexts.back().period_index, s.cycles + s.periods_skipped);
}

TEST(ControlLoop, CycleJustOverOnePeriodSkipsExactlyOne) {
  FakeClock clock;
  Recorder rec(clock, 10'000);
  rec.slow_cycle = 3;
  rec.slow_ns = 1'000'001;
  ControlLoop loop(config(1000.0, 10), rec, clock);
  const LoopStats& s = loop.run();
  EXPECT_EQ(s.overruns, 1U);
  EXPECT_EQ(s.periods_skipped, 1U);
}

TEST(ControlLoop, CycleExactlyOnePeriodLongIsNotAnOverrun) {
  FakeClock clock;
  Recorder rec(clock, 1'000'000);
  ControlLoop loop(config(1000.0, 10), rec, clock);
  EXPECT_EQ(loop.run().overruns, 0U);
}

TEST(ControlLoop, FinishedAndFaultStopTheLoopAndReachOnStop) {
  {
    FakeClock clock;
    Recorder rec(clock, 1000);
    rec.finish_at = 4;
    ControlLoop loop(config(500.0, 0), rec, clock);
    EXPECT_EQ(loop.run().cycles, 5U);
    EXPECT_EQ(rec.stop, StopReason::kFinished);
  }
  {
    FakeClock clock;
    Recorder rec(clock, 1000);
    rec.fault_at = 0;
    ControlLoop loop(config(500.0, 0), rec, clock);
    EXPECT_EQ(loop.run().stop_reason, StopReason::kFault);
    EXPECT_EQ(rec.stop, StopReason::kFault);
  }
}

TEST(ControlLoop, StatsResetClearsCountersButNotTheGrid) {
  FakeClock clock;
  struct ResetAt : ControlCycle {
    FakeClock* clock = nullptr;
    ControlLoop* loop = nullptr;
    std::uint64_t last_index = 0;
    CycleStatus on_cycle(const CycleContext& c) noexcept override {
      clock->advance(c.cycle == 2 ? 2'500'000 : 10'000);  // one overrun before the reset
      if (c.cycle == 5) {
        loop->request_stats_reset();
      }
      last_index = c.period_index;
      return c.cycle == 19 ? CycleStatus::kFinished : CycleStatus::kContinue;
    }
  } cycle;
  cycle.clock = &clock;
  ControlLoop loop(config(1000.0, 0), cycle, clock);
  cycle.loop = &loop;
  const LoopStats& s = loop.run();
  EXPECT_EQ(s.cycles, 14U) << "cycles 6..19 counted after the reset in cycle 5";
  EXPECT_EQ(s.overruns, 0U);
  EXPECT_EQ(s.wake_latency.count(), 14U);
  EXPECT_TRUE(loop.stats_reset_done());
  EXPECT_EQ(cycle.last_index, 20U + 2U) << "grid index keeps counting the 2 skipped periods";
}

TEST(ControlLoop, RejectsRatesOutsideTheSupportedRange) {
  FakeClock clock;
  Recorder rec(clock, 0);
  EXPECT_THROW(ControlLoop(config(0.0, 1), rec, clock), std::invalid_argument);
  EXPECT_THROW(ControlLoop(config(20000.0, 1), rec, clock), std::invalid_argument);
  EXPECT_EQ(period_ns_of(250.0), 4'000'000);
  EXPECT_EQ(period_ns_of(1000.0), 1'000'000);
}

}  // namespace
}  // namespace rhp::rt
