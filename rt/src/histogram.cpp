#include "rhp/rt/histogram.h"

#include <algorithm>
#include <cmath>

namespace rhp::rt {
namespace {

// Bin widths and decade starts in ns, decade d covering [kDecadeStart[d], kDecadeStart[d+1]).
constexpr std::array<std::int64_t, 6> kDecadeStart{0,          100'000,     1'000'000,
                                                   10'000'000, 100'000'000, 1'000'000'000};
constexpr std::array<std::int64_t, 5> kWidth{100, 1'000, 10'000, 100'000, 1'000'000};

constexpr int first_bin_of_decade(int d) {
  return d == 0 ? 0 : Histogram::kFirstDecadeBins + (d - 1) * Histogram::kBinsPerDecade;
}

}  // namespace

int Histogram::bin_of(std::int64_t value_ns) noexcept {
  if (value_ns < 0) {
    value_ns = 0;
  }
  for (int d = 0; d < kDecades; ++d) {
    const auto du = static_cast<std::size_t>(d);
    if (value_ns < kDecadeStart[du + 1]) {
      return first_bin_of_decade(d) + static_cast<int>((value_ns - kDecadeStart[du]) / kWidth[du]);
    }
  }
  return kBinCount - 1;
}

std::int64_t Histogram::bin_lower_ns(int bin) noexcept {
  if (bin >= kBinCount - 1) {
    return kDecadeStart.back();
  }
  for (int d = kDecades - 1; d >= 0; --d) {
    const int first = first_bin_of_decade(d);
    if (bin >= first) {
      const auto du = static_cast<std::size_t>(d);
      return kDecadeStart[du] + (bin - first) * kWidth[du];
    }
  }
  return 0;
}

std::int64_t Histogram::bin_upper_ns(int bin) noexcept {
  if (bin >= kBinCount - 1) {
    return std::numeric_limits<std::int64_t>::max();
  }
  return bin_lower_ns(bin + 1);
}

void Histogram::record(std::int64_t value_ns) noexcept {
  if (value_ns < 0) {
    ++negative_;
    value_ns = 0;
  }
  ++bins_[static_cast<std::size_t>(bin_of(value_ns))];
  ++count_;
  min_ns_ = std::min(min_ns_, value_ns);
  max_ns_ = std::max(max_ns_, value_ns);
  sum_ns_ += static_cast<long double>(value_ns);
}

void Histogram::reset() noexcept {
  *this = Histogram{};
}

double Histogram::mean_ns() const noexcept {
  return count_ ? static_cast<double>(sum_ns_ / static_cast<long double>(count_)) : 0.0;
}

std::int64_t Histogram::quantile_ns(double q) const noexcept {
  if (count_ == 0) {
    return 0;
  }
  q = std::clamp(q, 0.0, 1.0);
  auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
  rank = std::clamp<std::uint64_t>(rank, 1, count_);
  std::uint64_t seen = 0;
  for (int b = 0; b < kBinCount; ++b) {
    seen += bins_[static_cast<std::size_t>(b)];
    if (seen >= rank) {
      return std::min(bin_upper_ns(b), max_ns_);
    }
  }
  return max_ns_;
}

void Histogram::merge(const Histogram& other) noexcept {
  for (std::size_t b = 0; b < bins_.size(); ++b) {
    bins_[b] += other.bins_[b];
  }
  if (other.count_ > 0) {
    min_ns_ = std::min(min_ns_, other.min_ns_);
    max_ns_ = std::max(max_ns_, other.max_ns_);
  }
  count_ += other.count_;
  negative_ += other.negative_;
  sum_ns_ += other.sum_ns_;
}

}  // namespace rhp::rt
