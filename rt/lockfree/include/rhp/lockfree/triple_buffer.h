#pragma once
// Triple buffer: a wait-free single-writer / single-reader "newest value wins" exchange with
// in-place access to the slots (for large values whose heap storage must be reused).
//
// Three preallocated slots: the writer owns one (back), the reader owns one (front), the third
// (middle) is exchanged through one atomic byte that also carries a "fresh" bit. Neither side
// ever blocks, spins or allocates: `publish` and `update` are one atomic exchange each. The
// reader always gets the newest published value; older unread values are overwritten (the
// writer is told, so it can count them as dropped).
//
// Contract:
//  - At most one writer thread and one reader thread at a time.
//  - The writer may touch back() only between publishes; the reader may touch front() only
//    between updates. Each owns its slot exclusively in that interval.
//  - A slot's heap storage (vectors inside T) is reused: assign into it rather than replacing it,
//    and reserve capacity up front (for_each_slot) if the writer must not allocate.
//  - Values hop between slots, so a slot the writer gets back after publish() holds some older
//    value, not the one it just published: the writer fills every field it means to send.
//
// Memory ordering (why):
//  - publish() exchanges middle_ with acq_rel: the release half makes the writer's writes to the
//    slot it hands over visible to the reader that later takes it; the acquire half orders the
//    reader's last use of the slot the writer gets back (the reader handed it over with a
//    release) before the writer's next writes into it.
//  - update() exchanges middle_ with acq_rel for the symmetric reasons: acquire to see the
//    published contents, release to hand back the old front slot only after the reader is done.
//  - The fresh-bit tests before the exchange (update(), has_fresh()) are relaxed: they only
//    decide whether to exchange; all synchronisation happens through the exchange itself.

#include <array>
#include <atomic>
#include <cstdint>

namespace rhp::lockfree {

template <typename T>
class TripleBuffer {
 public:
  explicit TripleBuffer(const T& initial = T{}) : slots_{initial, initial, initial} {}
  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;

  /// Writer: the slot to fill before `publish`.
  [[nodiscard]] T& back() noexcept { return slots_[back_]; }
  /// Writer: makes back() the newest value; returns true if it overwrote a value the reader had
  /// not taken yet.
  bool publish() noexcept {
    const std::uint8_t previous =
        middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel);
    back_ = previous & kIndexMask;
    return (previous & kFresh) != 0;
  }

  /// Reader: takes the newest value into front() if one was published since the last update;
  /// returns whether front() changed.
  [[nodiscard]] bool update() noexcept {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    const std::uint8_t previous = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = previous & kIndexMask;
    return true;
  }
  /// Reader: the value taken by the last successful update (the initial value before that).
  [[nodiscard]] T& front() noexcept { return slots_[front_]; }
  [[nodiscard]] const T& front() const noexcept { return slots_[front_]; }

  /// Either side: whether a published value awaits the reader. A hint (relaxed): it may be stale
  /// by the time the caller acts on it, and it gives no access to the value.
  [[nodiscard]] bool has_fresh() const noexcept {
    return (middle_.load(std::memory_order_relaxed) & kFresh) != 0;
  }

  /// For preallocation before the threads start (not thread-safe).
  template <typename F>
  void for_each_slot(F&& f) {
    for (T& slot : slots_) f(slot);
  }

 private:
  static constexpr std::uint8_t kFresh = 0x4;
  static constexpr std::uint8_t kIndexMask = 0x3;
  std::array<T, 3> slots_;
  std::uint8_t back_ = 0;                ///< writer-owned
  std::uint8_t front_ = 1;               ///< reader-owned
  std::atomic<std::uint8_t> middle_{2};  ///< shared: index | kFresh
};

}  // namespace rhp::lockfree
