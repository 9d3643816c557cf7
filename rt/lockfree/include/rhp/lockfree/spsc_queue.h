#pragma once
// Bounded single-producer / single-consumer FIFO queue, wait-free on both sides.
//
// Contract:
//  - Exactly one thread calls try_push() and exactly one (other, or the same) thread calls
//    try_pop() at a time, for the queue's lifetime. dropped(), size_approx() and capacity() may
//    be called from any thread.
//  - Neither side allocates, locks, blocks or makes a system call. A full queue makes try_push()
//    return false and counts a drop; the caller decides what that means (drop and count, never
//    wait). The oldest elements are kept: a full queue refuses the *newest* element. For "the
//    reader wants the newest value" use LatestMailbox (latest_mailbox.h) instead.
//  - Capacity is a power of two fixed at compile time; all storage lives inside the object, so
//    place large queues on the heap *before* the real-time loop starts.
//  - try_push() copy-assigns into a slot, try_pop() move-assigns out of it: if T owns heap
//    storage, the consumer's move may free the old storage of `out` (keep such T off the RT side
//    or make its moves not allocate).
//
// Memory ordering (why each order is what it is):
//  - tail_ (written by the producer only) is stored with release after the slot is written; the
//    consumer loads it with acquire before reading the slot. That pair makes the slot's contents
//    visible to the consumer.
//  - head_ (written by the consumer only) is stored with release after the slot was read (moved
//    from); the producer loads it with acquire before overwriting that slot. That pair makes the
//    consumer's read finish before the producer's next write of the same slot (no torn reads).
//  - Each side loads its *own* index relaxed: no other thread writes it.
//  - Each side keeps a plain cached copy of the other side's index and reloads it only when the
//    cache says full (producer) or empty (consumer); the common case touches one shared line.
//  - head_ and tail_ sit on separate cache lines (no false sharing between the two sides).
//  - Indices are 64-bit and never wrap in practice (2^64 operations); slot = index & (Capacity-1).

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>

namespace rhp::lockfree {

/// Destructive-interference distance assumed for x86-64 and most AArch64 cores.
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

  /// Producer side. Returns false (counting a drop, leaving the queue unchanged) when full.
  [[nodiscard]] bool try_push(const T& value) noexcept(std::is_nothrow_copy_assignable_v<T>) {
    const std::uint64_t tail = tail_.load(std::memory_order_relaxed);
    if (tail - head_cache_ == Capacity) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail - head_cache_ == Capacity) {
        dropped_.fetch_add(1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[tail & kMask] = value;
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  /// Consumer side. Returns false when empty; otherwise moves the oldest element into `out`.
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

  /// Number of queued elements: exact when called by either side while the other is idle,
  /// otherwise a value that was true at some instant during the call (0..Capacity).
  [[nodiscard]] std::size_t size_approx() const noexcept {
    // head first: a tail read after it is never older, so tail - head cannot underflow.
    const std::uint64_t head = head_.load(std::memory_order_acquire);
    const std::uint64_t tail = tail_.load(std::memory_order_acquire);
    return static_cast<std::size_t>(tail - head);
  }

  /// Elements refused because the queue was full, since construction. Relaxed: a statistic, it
  /// orders nothing else.
  [[nodiscard]] std::uint64_t dropped() const noexcept {
    return dropped_.load(std::memory_order_relaxed);
  }

  [[nodiscard]] static constexpr std::size_t capacity() noexcept { return Capacity; }

 private:
  static constexpr std::uint64_t kMask = Capacity - 1;

  // Consumer-owned line: the read index plus the consumer's cached copy of tail_.
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> head_{0};
  std::uint64_t tail_cache_ = 0;
  // Producer-owned line: the write index, the producer's cached copy of head_, the drop count.
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> tail_{0};
  std::uint64_t head_cache_ = 0;
  std::atomic<std::uint64_t> dropped_{0};
  alignas(kCacheLineBytes) std::array<T, Capacity> slots_{};
};

}  // namespace rhp::lockfree
