#pragma once
// The fixed-rate control loop (libfranka-style: the loop owns timing, the user supplies one
// callback per cycle).
//
// Timing contract:
//  - Deadlines lie on a fixed grid: deadline_k = t0 + k * period_ns, period_ns = round(1e9/rate).
//    The thread sleeps to each deadline with an absolute sleep (Clock::sleep_until_ns), so a late
//    wake-up never shifts later deadlines.
//  - Overrun policy: when a cycle ends after the next deadline has already passed, the loop does
//    not run the missed cycles back to back (no burst catch-up). It skips whole periods to the
//    first grid deadline still in the future, counts one overrun and the number of periods skipped,
//    and tells the next cycle how many periods it skipped (CycleContext::skipped_before) so the
//    callback can advance its trajectory by the right number of periods.
//  - Statistics per cycle, in fixed histograms: wake-up latency (wake - deadline), compute time
//    (duration of on_cycle), overrun bursts (periods skipped per overrun). The thread's CPU time
//    over the run is recorded too.
//
// Real-time contract: between on_start() and on_stop() the loop itself performs no allocation, no
// locking and no I/O besides the clock calls; on_cycle must keep that contract too (it is
// noexcept and returns a status instead of throwing). Stopping is a relaxed atomic flag polled
// once per cycle.

#include <atomic>
#include <cstdint>
#include <exception>
#include <memory>
#include <thread>

#include "rhp/lockfree/clock.h"
#include "rhp/rt/histogram.h"
#include "rhp/rt/rt_setup.h"

namespace rhp::rt {

enum class CycleStatus {
  kContinue,  ///< run the next cycle
  kFinished,  ///< the motion/task is complete: stop normally
  kFault,     ///< the callback detected a fault and already commanded a safe state: stop
};

enum class StopReason { kNotStopped, kRequested, kMaxCycles, kFinished, kFault };
[[nodiscard]] const char* to_string(StopReason reason) noexcept;

struct CycleContext {
  std::uint64_t cycle = 0;  ///< index of this cycle among the cycles actually run (never reset)
  std::uint64_t period_index = 0;  ///< grid index k of this cycle's deadline (counts skips)
  std::int64_t deadline_ns = 0;    ///< scheduled wake-up on the loop's clock
  std::int64_t wake_ns = 0;        ///< actual wake-up (clock read right after the sleep)
  std::int64_t period_ns = 0;
  std::uint32_t skipped_before = 0;  ///< periods skipped between the previous cycle and this one
};

/// One cycle of control work, called on the control thread.
class ControlCycle {
 public:
  virtual ~ControlCycle() = default;
  /// Once, on the control thread, after RT setup and before the first deadline. May allocate and
  /// throw (the loop then does not start; the exception reaches ControlLoop::join/run).
  virtual void on_start() {}
  /// Every cycle. Must not allocate, block or log synchronously.
  [[nodiscard]] virtual CycleStatus on_cycle(const CycleContext& context) noexcept = 0;
  /// Once, on the control thread, after the last cycle: put the hardware in a safe state here.
  virtual void on_stop(StopReason /*reason*/) noexcept {}
};

struct LoopConfig {
  double rate_hz = 250.0;  ///< [1, 10000]
  RtSettings rt;           ///< applied by the control thread before on_start()
  std::uint64_t max_cycles =
      0;  ///< stop after this many cycles (counted since the last stats reset); 0 = until stopped
};

struct LoopStats {
  static constexpr int kBurstBins = 17;  ///< overrun bursts of 1..15 periods; [16] = 16 or more
  Histogram wake_latency;
  Histogram compute;
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;         ///< cycles that ended after the next deadline
  std::uint64_t periods_skipped = 0;  ///< grid deadlines passed without a cycle
  std::uint64_t max_skip_burst = 0;
  std::uint64_t skip_bursts[kBurstBins] = {};
  std::int64_t period_ns = 0;
  std::int64_t elapsed_ns = 0;     ///< first deadline to end of the last cycle
  std::int64_t thread_cpu_ns = 0;  ///< control thread CPU time over the cycles
  StopReason stop_reason = StopReason::kNotStopped;
  RtSetupReport rt_report;

  [[nodiscard]] double cpu_ns_per_cycle() const noexcept {
    return cycles ? static_cast<double>(thread_cpu_ns) / static_cast<double>(cycles) : 0.0;
  }
};

/// Period of a rate, in ns; throws std::invalid_argument outside [1, 10000] Hz.
[[nodiscard]] std::int64_t period_ns_of(double rate_hz);

class ControlLoop {
 public:
  /// `cycle` and `clock` must outlive the loop; `clock` is the process's time base (the one the
  /// CANopen master and the logs read too). Throws std::invalid_argument on a bad rate.
  ControlLoop(const LoopConfig& config, ControlCycle& cycle,
              lockfree::Clock& clock = lockfree::monotonic_clock());
  ~ControlLoop();
  ControlLoop(const ControlLoop&) = delete;
  ControlLoop& operator=(const ControlLoop&) = delete;

  /// Runs the loop on the calling thread until it stops. RT settings apply to the calling thread.
  /// Throws RtSetupError (policy enforce) or whatever on_start() throws.
  const LoopStats& run();

  /// Runs the loop on a new thread; join() waits and rethrows a setup/on_start exception.
  void start();
  void join();

  /// Asks the loop to stop after the current cycle. Async-signal-safe (a lock-free atomic store).
  void request_stop() noexcept { stop_requested_.store(true, std::memory_order_relaxed); }

  /// Asks the control thread to clear the statistics (histograms, counters, CPU time) after the
  /// current cycle, e.g. to measure only a loaded phase. The clear itself runs on the control
  /// thread (a memset of the histograms, no allocation).
  void request_stats_reset() noexcept { reset_requested_.store(true, std::memory_order_release); }
  /// True once a requested reset has been carried out.
  [[nodiscard]] bool stats_reset_done() const noexcept {
    return !reset_requested_.load(std::memory_order_acquire);
  }

  /// Fault injection for tests of a supervisor (a daemon's stall detection): the control
  /// thread, before its next cycle, blocks for `ns` as a hung driver or a starved thread would.
  /// Any thread; a production caller never sets it.
  void inject_stall(std::int64_t ns) noexcept { stall_ns_.store(ns, std::memory_order_relaxed); }

  /// Valid after run() returned or join() returned.
  [[nodiscard]] const LoopStats& stats() const noexcept { return *stats_; }

 private:
  void run_cycles();

  LoopConfig config_;
  ControlCycle& cycle_;
  lockfree::Clock& clock_;
  std::int64_t period_ns_;
  std::unique_ptr<LoopStats> stats_;
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> reset_requested_{false};
  std::atomic<std::int64_t> stall_ns_{0};
  std::thread thread_;
  std::exception_ptr error_;
};

}  // namespace rhp::rt
