#pragma once
// Latest-value mailbox: a single slot where the newest value wins. The writer never blocks and
// never fails; the reader always gets the newest value written since its last read, or learns
// that nothing new was written. Intermediate values the reader did not take are lost (counted).
//
// Use it where the reader wants the current state (a status snapshot, the latest estimate), not
// every value: a queue (spsc_queue.h) would hand the reader stale values first, or, when full,
// refuse the newest one.
//
// Contract: one writer thread and one reader thread at a time. write() and read() are wait-free
// (one atomic exchange each plus one copy of T), never allocate for trivially copyable T, and
// never block. T must be nothrow copy-assignable.
//
// Built on TripleBuffer (triple_buffer.h), whose exchange carries the memory ordering: the
// writer's copy into its slot happens-before the reader's copy out of the same slot.

#include <atomic>
#include <cstdint>
#include <type_traits>

#include "rhp/lockfree/triple_buffer.h"

namespace rhp::lockfree {

template <typename T>
class LatestMailbox {
  static_assert(std::is_nothrow_copy_assignable_v<T>,
                "LatestMailbox values must be nothrow copy-assignable");

 public:
  explicit LatestMailbox(const T& initial = T{}) : buffer_(initial) {}

  /// Writer: makes `value` the newest. Never blocks, never fails.
  void write(const T& value) noexcept {
    buffer_.back() = value;
    if (buffer_.publish()) overwritten_.fetch_add(1, std::memory_order_relaxed);
  }

  /// Reader: copies the newest value into `out` and returns true if one was written since the
  /// last successful read; returns false (leaving `out` untouched) otherwise.
  [[nodiscard]] bool read(T& out) noexcept {
    if (!buffer_.update()) return false;
    out = buffer_.front();
    return true;
  }

  /// Values overwritten before the reader took them, since construction (any thread; relaxed,
  /// a statistic).
  [[nodiscard]] std::uint64_t overwritten() const noexcept {
    return overwritten_.load(std::memory_order_relaxed);
  }

 private:
  TripleBuffer<T> buffer_;
  std::atomic<std::uint64_t> overwritten_{0};
};

}  // namespace rhp::lockfree
