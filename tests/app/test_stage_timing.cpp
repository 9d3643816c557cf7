// The stage timing of an executed action (rhp/app/stage_timing.h): durations from the stamps in
// chain order, what is left out without a camera frame, the JSON rhpd records, and the session's
// histograms (nearest-rank quantiles, power-of-two buckets).
#include <gtest/gtest.h>

#include "rhp/app/stage_timing.h"

namespace rhp::app {
namespace {

StageStamps with_frame() {
  StageStamps s;
  s.request_id = 12;
  s.frame = 340;
  s.capture_ns = 1'000'000'000;
  s.perceived_ns = 1'012'000'000;  // perception 12 ms
  s.observed_ns = 1'020'000'000;   // 8 ms until the executive took it
  s.requested_ns = 1'020'500'000;  // 0.5 ms to the request
  s.queue_ns = 300'000;            // 0.3 ms queued
  s.search_ns = 250'000'000;       // 250 ms searching
  s.published_ns = 1'271'000'000;
  s.first_setpoint_ns = 1'400'000'000;  // 129 ms until the trajectory began
  return s;
}

TEST(StageTiming, DurationsFollowTheChainFromCaptureToFirstSetpoint) {
  const auto d = stage_durations(with_frame());
  ASSERT_EQ(kStageNames.size(), d.size());
  EXPECT_EQ(*d[0], 12'000'000);   // perception
  EXPECT_EQ(*d[1], 8'000'000);    // to_executive
  EXPECT_EQ(*d[2], 500'000);      // to_request
  EXPECT_EQ(*d[3], 300'000);      // queue
  EXPECT_EQ(*d[4], 250'000'000);  // search
  EXPECT_EQ(*d[5], 129'000'000);  // to_first_setpoint
  EXPECT_EQ(*d[6], 400'000'000);  // end_to_end: capture to first setpoint
}

TEST(StageTiming, WithoutACameraFrameTheChainStartsAtTheObservation) {
  StageStamps s = with_frame();
  s.frame.reset();
  s.capture_ns.reset();
  s.perceived_ns.reset();
  const auto d = stage_durations(s);
  EXPECT_FALSE(d[0].has_value());
  EXPECT_FALSE(d[1].has_value());
  EXPECT_EQ(*d[6], 380'000'000);  // observed to first setpoint
  const nlohmann::json j = stage_json(s);
  EXPECT_FALSE(j["durations_ns"].contains("perception"));
  EXPECT_FALSE(j["stamps"].contains("capture_ns"));
  EXPECT_EQ(j["durations_ns"]["end_to_end"], 380'000'000);
}

TEST(StageTiming, TheJsonCarriesStampsAndDurations) {
  const nlohmann::json j = stage_json(with_frame());
  EXPECT_EQ(j["request_id"], 12);
  EXPECT_EQ(j["stamps"]["frame"], 340);
  EXPECT_EQ(j["stamps"]["capture_ns"], 1'000'000'000);
  EXPECT_EQ(j["stamps"]["first_setpoint_ns"], 1'400'000'000);
  for (const char* name : kStageNames) EXPECT_TRUE(j["durations_ns"].contains(name)) << name;
  EXPECT_EQ(j["durations_ns"]["search"], 250'000'000);
}

TEST(StageTiming, HistogramsGiveNearestRankQuantilesAndPowerOfTwoBuckets) {
  StageHistograms h;
  for (int k = 1; k <= 100; ++k) {
    StageStamps s = with_frame();
    s.search_ns = k * 1'000'000;  // 1..100 ms
    h.add(s);
  }
  const std::size_t search = 4;
  EXPECT_EQ(h.count(search), 100u);
  EXPECT_EQ(h.quantile_ns(search, 0.5), 50'000'000);
  EXPECT_EQ(h.quantile_ns(search, 0.99), 99'000'000);
  EXPECT_EQ(h.quantile_ns(search, 1.0), 100'000'000);
  const nlohmann::json j = h.summary();
  EXPECT_EQ(j["search"]["count"], 100);
  EXPECT_EQ(j["search"]["max_ns"], 100'000'000);
  EXPECT_EQ(j["search"]["min_ns"], 1'000'000);
  std::uint64_t total = 0;
  for (const auto& b : j["search"]["buckets"]) {
    const std::uint64_t from = b["from_ns"];
    // 1 ms = 1e6 ns lies in [2^19, 2^20); 100 ms in [2^26, 2^27).
    EXPECT_GE(from, std::uint64_t{1} << 19);
    EXPECT_LE(from, std::uint64_t{1} << 26);
    total += b["count"].get<std::uint64_t>();
  }
  EXPECT_EQ(total, 100u) << "every sample in exactly one bucket";
  EXPECT_EQ(h.quantile_ns(0, 0.5), 12'000'000) << "the other stages are kept too";
}

TEST(StageTiming, AnEmptySessionHasZeroCountsNotGarbage) {
  const StageHistograms h;
  const nlohmann::json j = h.summary();
  for (const char* name : kStageNames) {
    EXPECT_EQ(j[name]["count"], 0) << name;
    EXPECT_EQ(j[name]["p99_ns"], 0) << name;
    EXPECT_TRUE(j[name]["buckets"].empty()) << name;
  }
}

}  // namespace
}  // namespace rhp::app
