#pragma once
// Virtual time for the control loop: sleeping jumps to the deadline plus a configurable wake-up
// latency; a cycle "takes time" by advancing the clock. Deterministic, no wall-time dependence.
// Single-threaded (the loop's thread only); lockfree::ManualClock is the thread-safe one.
#include <algorithm>
#include <cstdint>

#include "rhp/lockfree/clock.h"

namespace rhp::rt::testing {

class FakeClock final : public lockfree::Clock {
 public:
  explicit FakeClock(std::int64_t start_ns = 1'000'000'000) : now_(start_ns) {}
  std::int64_t now_ns() const noexcept override { return now_; }
  void sleep_until_ns(std::int64_t deadline_ns) noexcept override {
    ++sleeps_;
    now_ = std::max(now_, deadline_ns) + wake_latency_ns_;
  }
  void advance(std::int64_t ns) noexcept { now_ += ns; }
  void set_wake_latency(std::int64_t ns) noexcept { wake_latency_ns_ = ns; }
  [[nodiscard]] std::uint64_t sleeps() const noexcept { return sleeps_; }

 private:
  std::int64_t now_;
  std::int64_t wake_latency_ns_ = 0;
  std::uint64_t sleeps_ = 0;
};

}  // namespace rhp::rt::testing
