#pragma once
// Bounded single-producer / single-consumer queue, wait-free on both sides.
//
// Contract: exactly one thread calls try_push() and exactly one (other) thread calls try_pop()
// for the queue's lifetime. Neither call allocates, locks or blocks; a full queue makes
// try_push() return false (the caller decides: drop and count, never wait). Capacity is a power of
// two fixed at compile time; all storage lives inside the object, so place large queues on the
// heap *before* the real-time loop starts.
//
// Memory ordering: the producer publishes a slot with a release store of tail_, the consumer
// acquires it; symmetric for head_. Each index sits on its own cache line (no false sharing), and
// each side keeps a cached copy of the other's index so the common case touches one shared line.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>

namespace rhp::rt {

inline constexpr std::size_t kCacheLineBytes = 64;

template <typename T, std::size_t Capacity>
class SpscQueue {
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0,
                "SpscQueue capacity must be a power of two >= 2");
  static_assert(std::is_nothrow_default_constructible_v<T> && std::is_nothrow_move_assignable_v<T>,
                "SpscQueue elements must be nothrow default-constructible and move-assignable");

 public:
  SpscQueue() = default;
  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;

  /// Producer side. Returns false (and leaves `value` untouched) when the queue is full.
  [[nodiscard]] bool try_push(const T& value) noexcept(std::is_nothrow_copy_assignable_v<T>) {
    const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
    if (tail - head_cache_ == Capacity) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail - head_cache_ == Capacity) {
        return false;
      }
    }
    slots_[tail & kMask] = value;
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  /// Consumer side. Returns false when the queue is empty; otherwise moves the oldest element
  /// into `out`.
  [[nodiscard]] bool try_pop(T& out) noexcept {
    const std::uint64_t head = head_.load(std::memory_order_relaxed);
    if (head == tail_cache_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head == tail_cache_) {
        return false;
      }
    }
    out = std::move(slots_[head & kMask]);
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  /// Approximate number of queued elements; exact when called by either side while the other is
  /// idle.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_acquire);
    const std::uint64_t head = head_.load(std::memory_order_acquire);
    return static_cast<std::size_t>(tail - head);
  }

  [[nodiscard]] static constexpr std::size_t capacity() noexcept { return Capacity; }

 private:
  static constexpr std::uint64_t kMask = Capacity - 1;

  // Consumer-owned line: the read index plus the consumer's cached copy of tail_.
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> head_{0};
  std::uint64_t tail_cache_ = 0;
  // Producer-owned line.
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> tail_{0};
  std::uint64_t head_cache_ = 0;
  alignas(kCacheLineBytes) std::array<T, Capacity> slots_{};
};

}  // namespace rhp::rt
