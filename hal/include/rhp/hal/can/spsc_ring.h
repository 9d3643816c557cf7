#pragma once
// Fixed-capacity single-producer single-consumer ring. Wait-free on both sides, no allocation
// after construction: the real-time thread pushes (log lines, CAN log records, events), a
// non-real-time thread pops. Exactly one thread may push and exactly one may pop.

#include <array>
#include <atomic>
#include <cstddef>
#include <type_traits>

namespace rhp::hal::can {

template <typename T, std::size_t Capacity>
class SpscRing {
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "capacity must be 2^n");
  static_assert(std::is_trivially_copyable_v<T>, "ring elements are copied by value");

 public:
  /// Producer side. Returns false (and counts a drop) when the ring is full; never blocks.
  [[nodiscard]] bool try_push(const T& value) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_.load(std::memory_order_acquire) >= Capacity) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    slots_[head & (Capacity - 1)] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  /// Consumer side. Returns false when empty.
  [[nodiscard]] bool try_pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_.load(std::memory_order_acquire)) return false;
    out = slots_[tail & (Capacity - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  /// Elements lost because the ring was full (any thread may read).
  [[nodiscard]] std::size_t dropped() const noexcept {
    return dropped_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] static constexpr std::size_t capacity() { return Capacity; }

 private:
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
  alignas(64) std::atomic<std::size_t> dropped_{0};
  std::array<T, Capacity> slots_{};
};

}  // namespace rhp::hal::can
