#pragma once
// Time sources for the control loop. All times are int64 nanoseconds on one clock.
//
// The loop talks to a Clock interface so that tests can drive it with virtual time (overrun
// accounting is then checked in periods, not wall time). MonotonicClock is the real one:
// CLOCK_MONOTONIC read through the vDSO and clock_nanosleep(TIMER_ABSTIME) for absolute deadlines,
// so a late wake-up never shifts the grid of later deadlines.

#include <cstdint>
#include <ctime>

namespace rhp::rt {

inline constexpr std::int64_t kNsPerSecond = 1'000'000'000;

[[nodiscard]] inline std::int64_t to_ns(const timespec& ts) noexcept {
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerSecond + ts.tv_nsec;
}
[[nodiscard]] inline timespec to_timespec(std::int64_t ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / kNsPerSecond);
  ts.tv_nsec = static_cast<long>(ns % kNsPerSecond);
  return ts;
}

/// CLOCK_MONOTONIC now, in ns.
[[nodiscard]] std::int64_t monotonic_now_ns() noexcept;
/// CPU time consumed by the calling thread, in ns (CLOCK_THREAD_CPUTIME_ID).
[[nodiscard]] std::int64_t thread_cpu_now_ns() noexcept;
/// CLOCK_REALTIME now, in ns (for log time stamps only; never for deadlines).
[[nodiscard]] std::int64_t realtime_now_ns() noexcept;

class Clock {
 public:
  virtual ~Clock() = default;
  [[nodiscard]] virtual std::int64_t now_ns() noexcept = 0;
  /// Sleeps until the absolute time `deadline_ns` (returns at once if it has passed). Must
  /// resume after EINTR until the deadline is reached.
  virtual void sleep_until_ns(std::int64_t deadline_ns) noexcept = 0;
};

/// CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME).
class MonotonicClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() noexcept override { return monotonic_now_ns(); }
  void sleep_until_ns(std::int64_t deadline_ns) noexcept override;
};

}  // namespace rhp::rt
