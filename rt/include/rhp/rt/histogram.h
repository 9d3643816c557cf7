#pragma once
// Fixed-size latency histogram for the real-time thread.
//
// Contract: record() is O(1), never allocates, never blocks and is noexcept; all storage lives
// inside the object (about 37 KiB), so construct it before the loop starts (not on a small RT
// stack). Not thread-safe: one writer; read it (percentiles) after the writer stopped or from the
// writer's own thread.
//
// Resolution is log-linear by decade, so relative error stays <= 1% above 10 us:
//   [0, 100 us)     0.1 us bins     [100 us, 1 ms)  1 us bins     [1 ms, 10 ms)  10 us bins
//   [10 ms, 100 ms) 100 us bins     [100 ms, 1 s)   1 ms bins     >= 1 s         one overflow bin
// min, max and the sum are kept exactly.

#include <array>
#include <cstdint>
#include <limits>

namespace rhp::rt {

class Histogram {
 public:
  static constexpr int kBinsPerDecade = 900;  // bins of the 2nd..5th decades
  static constexpr int kFirstDecadeBins = 1000;
  static constexpr int kDecades = 5;
  static constexpr int kBinCount = kFirstDecadeBins + (kDecades - 1) * kBinsPerDecade + 1;

  /// Records one sample in nanoseconds. Negative samples (a clock that went backwards, e.g. a
  /// wake-up "before" its deadline) are clamped to 0 and counted in negative_count().
  void record(std::int64_t value_ns) noexcept;

  void reset() noexcept;

  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  [[nodiscard]] std::uint64_t negative_count() const noexcept { return negative_; }
  [[nodiscard]] std::int64_t min_ns() const noexcept { return count_ ? min_ns_ : 0; }
  [[nodiscard]] std::int64_t max_ns() const noexcept { return count_ ? max_ns_ : 0; }
  [[nodiscard]] double mean_ns() const noexcept;

  /// Value at quantile q in [0, 1], in ns: the upper edge of the bin holding the ceil(q*count)-th
  /// smallest sample, capped at max_ns() (conservative: never below the true quantile by more
  /// than rounding, never above the observed maximum). 0 when empty.
  [[nodiscard]] std::int64_t quantile_ns(double q) const noexcept;

  /// Adds another histogram's samples (e.g. to merge runs).
  void merge(const Histogram& other) noexcept;

  /// Bin index of a value and the [lower, upper) edges of a bin, in ns; exposed for tests.
  [[nodiscard]] static int bin_of(std::int64_t value_ns) noexcept;
  [[nodiscard]] static std::int64_t bin_lower_ns(int bin) noexcept;
  [[nodiscard]] static std::int64_t bin_upper_ns(int bin) noexcept;
  [[nodiscard]] std::uint64_t bin_count(int bin) const noexcept {
    return bins_[static_cast<std::size_t>(bin)];
  }

 private:
  std::array<std::uint64_t, kBinCount> bins_{};
  std::uint64_t count_ = 0;
  std::uint64_t negative_ = 0;
  std::int64_t min_ns_ = std::numeric_limits<std::int64_t>::max();
  std::int64_t max_ns_ = 0;
  long double sum_ns_ = 0.0L;
};

}  // namespace rhp::rt
