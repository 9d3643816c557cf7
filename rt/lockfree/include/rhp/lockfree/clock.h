#pragma once
// The one time base of the process: int64 nanoseconds on an injectable monotonic clock.
//
// Everything that stamps or times something — the control loop's deadlines, the planner's
// deadlines and result stamps, the CANopen master's supervision (heartbeat and TPDO timeouts),
// the RT log and the CAN log — takes a `Clock&` and reads `now_ns()` from it. The process wires
// one clock into all of them: MonotonicClock on the robot, ManualClock when a recorded session
// is replayed on virtual time or a test drives time step by step. Times from different clocks
// are never compared.
//
// Wall time (CLOCK_REALTIME) is not a time base: it steps (NTP, an operator's `date`), so
// durations and orderings taken from it can be negative. It appears only where a file format
// demands it (the can-utils log's `(sec.usec)` stamp): such a writer records
// wall_minus_monotonic_ns() once when it opens the file and writes monotonic + that offset, so
// its stamps look like wall time, never go backwards, and can be mapped back exactly.
//
// Why this lives in rhp::lockfree (a header-only, std-only target) and not in rt: hal (the CAN
// master, the CAN log) and sim (the planner thread) need the clock too, and hal may not depend
// on rt (rt depends on hal). Reading CLOCK_MONOTONIC is itself wait-free (vDSO, no system call
// on x86-64), so the clock belongs with the primitives the real-time side may use.

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <ctime>

namespace rhp::lockfree {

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
[[nodiscard]] inline std::int64_t monotonic_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return to_ns(ts);
}
/// CPU time consumed by the calling thread, in ns (CLOCK_THREAD_CPUTIME_ID). A measure of work,
/// not a time base.
[[nodiscard]] inline std::int64_t thread_cpu_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return to_ns(ts);
}
/// CLOCK_REALTIME now, in ns. Only for wall_minus_monotonic_ns(): never for stamps or deadlines.
[[nodiscard]] inline std::int64_t realtime_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return to_ns(ts);
}

/// CLOCK_REALTIME - CLOCK_MONOTONIC now, in ns: the offset that maps a monotonic stamp to wall
/// time. The realtime read is bracketed by two monotonic reads and the tightest of three tries
/// is kept (error below the bracket's half-width, typically < 1 us). Call it once per file.
[[nodiscard]] inline std::int64_t wall_minus_monotonic_ns() noexcept {
  std::int64_t best_width = INT64_MAX;
  std::int64_t offset = 0;
  for (int attempt = 0; attempt < 3; ++attempt) {
    const std::int64_t before = monotonic_now_ns();
    const std::int64_t wall = realtime_now_ns();
    const std::int64_t after = monotonic_now_ns();
    if (after - before < best_width) {
      best_width = after - before;
      offset = wall - (before + (after - before) / 2);
    }
  }
  return offset;
}

/// A source of monotonic time. now_ns() must be callable from any thread concurrently and never
/// decrease (across threads too: a reading that happens-after another is not smaller).
class Clock {
 public:
  virtual ~Clock() = default;
  [[nodiscard]] virtual std::int64_t now_ns() const noexcept = 0;
  /// Sleeps the calling thread until the absolute time `deadline_ns` (returns at once if it has
  /// passed). Resumes after EINTR until the deadline is reached.
  virtual void sleep_until_ns(std::int64_t deadline_ns) noexcept = 0;
};

/// CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME): a late wake-up never shifts the grid of
/// later absolute deadlines. Stateless: one instance may serve the whole process.
class MonotonicClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() const noexcept override { return monotonic_now_ns(); }
  void sleep_until_ns(std::int64_t deadline_ns) noexcept override {
    const timespec ts = to_timespec(deadline_ns);
    // clock_nanosleep returns the error number (not -1/errno). With TIMER_ABSTIME, restarting
    // after a signal with the same absolute time is exact.
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
  }
};

/// The process-wide MonotonicClock: the default wherever no clock is injected.
[[nodiscard]] inline MonotonicClock& monotonic_clock() noexcept {
  static MonotonicClock clock;
  return clock;
}

/// Virtual time: moves only when told (set/advance) or when a sleeper "sleeps" to a deadline,
/// which jumps the clock there at once. For replaying recorded sessions and for deterministic
/// tests of timeouts. now_ns() may be read from any thread; the clock is advanced by one driving
/// thread at a time (advance/set/sleep_until_ns from several threads is safe but their order is
/// whatever the threads race to). Never goes backwards: set() to an earlier time is ignored.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(std::int64_t start_ns = kNsPerSecond) noexcept : now_(start_ns) {}
  // acquire pairs with the release in raise_to(): whatever the driving thread did before it
  // moved time is visible to a reader that sees the new time.
  [[nodiscard]] std::int64_t now_ns() const noexcept override {
    return now_.load(std::memory_order_acquire);
  }
  void sleep_until_ns(std::int64_t deadline_ns) noexcept override { raise_to(deadline_ns); }
  void advance(std::int64_t ns) noexcept { now_.fetch_add(std::max<std::int64_t>(ns, 0)); }
  void set(std::int64_t ns) noexcept { raise_to(ns); }

 private:
  void raise_to(std::int64_t ns) noexcept {
    std::int64_t current = now_.load(std::memory_order_relaxed);
    while (current < ns && !now_.compare_exchange_weak(current, ns, std::memory_order_release,
                                                       std::memory_order_relaxed)) {
    }
  }
  std::atomic<std::int64_t> now_;
};

}  // namespace rhp::lockfree
