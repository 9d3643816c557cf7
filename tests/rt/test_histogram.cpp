#include <gtest/gtest.h>

#include "rhp/rt/histogram.h"

namespace rhp::rt {
namespace {

TEST(Histogram, BinEdgesAreContiguousAndMonotonic) {
  for (int b = 0; b + 1 < Histogram::kBinCount; ++b) {
    EXPECT_EQ(Histogram::bin_upper_ns(b), Histogram::bin_lower_ns(b + 1));
    EXPECT_LT(Histogram::bin_lower_ns(b), Histogram::bin_upper_ns(b));
    EXPECT_EQ(Histogram::bin_of(Histogram::bin_lower_ns(b)), b);
    EXPECT_EQ(Histogram::bin_of(Histogram::bin_upper_ns(b) - 1), b);
  }
  EXPECT_EQ(Histogram::bin_of(5'000'000'000), Histogram::kBinCount - 1);
}

TEST(Histogram, QuantilesOfAUniformSampleWithinOnePercent) {
  Histogram h;
  for (int us = 1; us <= 10'000; ++us) {
    h.record(static_cast<std::int64_t>(us) * 1000);
  }
  EXPECT_EQ(h.count(), 10'000U);
  EXPECT_EQ(h.min_ns(), 1000);
  EXPECT_EQ(h.max_ns(), 10'000'000);
  EXPECT_NEAR(static_cast<double>(h.quantile_ns(0.5)), 5e6, 0.01 * 5e6);
  EXPECT_NEAR(static_cast<double>(h.quantile_ns(0.99)), 9.9e6, 0.01 * 9.9e6);
  EXPECT_GE(h.quantile_ns(0.99), 9'900'000) << "upper edge: never below the true quantile";
  EXPECT_EQ(h.quantile_ns(1.0), h.max_ns());
  EXPECT_NEAR(h.mean_ns(), 5'000'500.0, 1.0);
}

TEST(Histogram, NegativeSamplesClampAndMergeAdds) {
  Histogram a;
  Histogram b;
  a.record(-5);
  a.record(150);
  b.record(2'000'000);
  a.merge(b);
  EXPECT_EQ(a.count(), 3U);
  EXPECT_EQ(a.negative_count(), 1U);
  EXPECT_EQ(a.min_ns(), 0);
  EXPECT_EQ(a.max_ns(), 2'000'000);
  EXPECT_EQ(a.quantile_ns(0.0), 100) << "first bin [0,100) upper edge";
  a.reset();
  EXPECT_EQ(a.count(), 0U);
  EXPECT_EQ(a.quantile_ns(0.5), 0);
}

}  // namespace
}  // namespace rhp::rt
