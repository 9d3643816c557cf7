#include "rhp/rt/control_loop.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rhp::rt {

const char* to_string(StopReason reason) noexcept {
  switch (reason) {
    case StopReason::kNotStopped:
      return "not stopped";
    case StopReason::kRequested:
      return "stop requested";
    case StopReason::kMaxCycles:
      return "cycle count reached";
    case StopReason::kFinished:
      return "finished";
    case StopReason::kFault:
      return "fault";
  }
  return "?";
}

std::int64_t period_ns_of(double rate_hz) {
  if (!(rate_hz >= 1.0 && rate_hz <= 10000.0)) {
    throw std::invalid_argument("control rate " + std::to_string(rate_hz) +
                                " Hz outside [1, 10000] Hz");
  }
  return static_cast<std::int64_t>(std::llround(1e9 / rate_hz));
}

ControlLoop::ControlLoop(const LoopConfig& config, ControlCycle& cycle, lockfree::Clock& clock)
    : config_(config),
      cycle_(cycle),
      clock_(clock),
      period_ns_(period_ns_of(config.rate_hz)),
      stats_(std::make_unique<LoopStats>()) {}

ControlLoop::~ControlLoop() {
  if (thread_.joinable()) {
    request_stop();
    thread_.join();
  }
}

const LoopStats& ControlLoop::run() {
  stats_->rt_report = apply_rt_settings(config_.rt);
  cycle_.on_start();
  run_cycles();
  return *stats_;
}

void ControlLoop::start() {
  if (thread_.joinable()) {
    throw std::logic_error("ControlLoop::start: already running");
  }
  error_ = nullptr;
  thread_ = std::thread([this] {
    try {
      run();
    } catch (...) {
      error_ = std::current_exception();
    }
  });
}

void ControlLoop::join() {
  if (thread_.joinable()) {
    thread_.join();
  }
  if (error_) {
    std::exception_ptr error = error_;
    error_ = nullptr;
    std::rethrow_exception(error);
  }
}

void ControlLoop::run_cycles() {
  LoopStats& stats = *stats_;
  stats.period_ns = period_ns_;
  const std::int64_t t0 = clock_.now_ns();
  std::int64_t cpu0 = lockfree::thread_cpu_now_ns();
  std::int64_t first_deadline = t0 + period_ns_;
  std::uint64_t period_index = 1;
  std::int64_t deadline = t0 + period_ns_;
  std::uint32_t skipped_before = 0;
  std::uint64_t cycle_index = 0;  // not cleared by a statistics reset
  std::int64_t end = t0;
  StopReason reason = StopReason::kNotStopped;

  while (reason == StopReason::kNotStopped) {
    if (stop_requested_.load(std::memory_order_relaxed)) {
      reason = StopReason::kRequested;
      break;
    }
    clock_.sleep_until_ns(deadline);
    // A plain load each cycle; the read-modify-write only when a stall was injected.
    if (stall_ns_.load(std::memory_order_relaxed) > 0) {
      const std::int64_t stall = stall_ns_.exchange(0, std::memory_order_relaxed);
      clock_.sleep_until_ns(clock_.now_ns() + stall);
    }
    const std::int64_t wake = clock_.now_ns();
    CycleContext context;
    context.cycle = cycle_index++;
    context.period_index = period_index;
    context.deadline_ns = deadline;
    context.wake_ns = wake;
    context.period_ns = period_ns_;
    context.skipped_before = skipped_before;
    const CycleStatus status = cycle_.on_cycle(context);
    end = clock_.now_ns();

    stats.wake_latency.record(wake - deadline);
    stats.compute.record(end - wake);
    ++stats.cycles;

    if (status == CycleStatus::kFinished) {
      reason = StopReason::kFinished;
    } else if (status == CycleStatus::kFault) {
      reason = StopReason::kFault;
    } else if (config_.max_cycles != 0 && stats.cycles >= config_.max_cycles) {
      reason = StopReason::kMaxCycles;
    }

    if (reset_requested_.load(std::memory_order_acquire)) {
      stats.wake_latency.reset();
      stats.compute.reset();
      stats.cycles = stats.overruns = stats.periods_skipped = stats.max_skip_burst = 0;
      for (auto& bin : stats.skip_bursts) {
        bin = 0;
      }
      cpu0 = lockfree::thread_cpu_now_ns();
      first_deadline = deadline + period_ns_;
      reset_requested_.store(false, std::memory_order_release);
    }

    // Next deadline: one period on, unless that one has passed already; then skip whole periods
    // to the first grid point still in the future.
    skipped_before = 0;
    if (end > deadline + period_ns_) {
      const auto missed = static_cast<std::uint64_t>((end - deadline) / period_ns_);
      ++stats.overruns;
      stats.periods_skipped += missed;
      stats.max_skip_burst = std::max(stats.max_skip_burst, missed);
      ++stats.skip_bursts[std::min<std::uint64_t>(missed, LoopStats::kBurstBins - 1)];
      skipped_before = static_cast<std::uint32_t>(std::min<std::uint64_t>(missed, UINT32_MAX));
      period_index += missed + 1;
      deadline += static_cast<std::int64_t>(missed + 1) * period_ns_;
    } else {
      period_index += 1;
      deadline += period_ns_;
    }
  }
  stats.thread_cpu_ns = lockfree::thread_cpu_now_ns() - cpu0;
  stats.elapsed_ns = end - first_deadline;
  stats.stop_reason = reason;
  cycle_.on_stop(reason);
}

}  // namespace rhp::rt
