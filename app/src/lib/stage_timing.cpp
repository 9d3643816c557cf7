#include "rhp/app/stage_timing.h"

#include <algorithm>
#include <cmath>

namespace rhp::app {

std::array<std::optional<std::int64_t>, kStageNames.size()> stage_durations(const StageStamps& s) {
  std::array<std::optional<std::int64_t>, kStageNames.size()> d;
  if (s.capture_ns && s.perceived_ns) d[0] = *s.perceived_ns - *s.capture_ns;
  if (s.perceived_ns) d[1] = s.observed_ns - *s.perceived_ns;
  d[2] = s.requested_ns - s.observed_ns;
  d[3] = s.queue_ns;
  d[4] = s.search_ns;
  d[5] = s.first_setpoint_ns - s.published_ns;
  d[6] = s.first_setpoint_ns - (s.capture_ns ? *s.capture_ns : s.observed_ns);
  return d;
}

nlohmann::json stage_json(const StageStamps& s) {
  nlohmann::json stamps = {{"observed_ns", s.observed_ns},
                           {"requested_ns", s.requested_ns},
                           {"published_ns", s.published_ns},
                           {"first_setpoint_ns", s.first_setpoint_ns}};
  if (s.frame) stamps["frame"] = *s.frame;
  if (s.capture_ns) stamps["capture_ns"] = *s.capture_ns;
  if (s.perceived_ns) stamps["perceived_ns"] = *s.perceived_ns;
  if (s.action_end_ns != 0) stamps["action_end_ns"] = s.action_end_ns;
  nlohmann::json durations = nlohmann::json::object();
  const auto d = stage_durations(s);
  for (std::size_t i = 0; i < kStageNames.size(); ++i) {
    if (d[i]) durations[kStageNames[i]] = *d[i];
  }
  return {{"request_id", s.request_id}, {"stamps", stamps}, {"durations_ns", durations}};
}

void StageHistograms::add(const StageStamps& s) {
  const auto d = stage_durations(s);
  for (std::size_t i = 0; i < kStageNames.size(); ++i) {
    if (d[i]) samples_[i].push_back(*d[i]);
  }
}

namespace {

/// Nearest rank of sorted samples: the smallest value with at least q of them at or below it.
std::int64_t nearest_rank(const std::vector<std::int64_t>& sorted, double q) {
  if (sorted.empty()) return 0;
  const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(sorted.size())));
  return sorted[std::clamp<std::size_t>(rank, 1, sorted.size()) - 1];
}

}  // namespace

std::int64_t StageHistograms::quantile_ns(std::size_t stage, double q) const {
  std::vector<std::int64_t> v = samples_[stage];
  std::sort(v.begin(), v.end());
  return nearest_rank(v, q);
}

nlohmann::json StageHistograms::summary() const {
  nlohmann::json out = nlohmann::json::object();
  for (std::size_t i = 0; i < kStageNames.size(); ++i) {
    std::vector<std::int64_t> v = samples_[i];  // sorted once for every quantile below
    std::sort(v.begin(), v.end());
    nlohmann::json buckets = nlohmann::json::array();
    std::vector<std::uint64_t> counts;
    const std::int64_t min = v.empty() ? 0 : v.front();
    const std::int64_t max = v.empty() ? 0 : std::max<std::int64_t>(v.back(), 0);
    for (const std::int64_t ns : v) {
      // A negative duration (a clock step between processes) counts in bucket 0, as 0 does.
      const std::uint64_t u = ns > 0 ? static_cast<std::uint64_t>(ns) : 0;
      std::size_t bucket = 0;
      while (bucket < 63 && (u >> (bucket + 1)) != 0) ++bucket;
      if (counts.size() <= bucket) counts.resize(bucket + 1, 0);
      ++counts[bucket];
    }
    for (std::size_t k = 0; k < counts.size(); ++k) {
      if (counts[k] != 0)
        buckets.push_back({{"from_ns", k == 0 ? 0 : std::uint64_t{1} << k}, {"count", counts[k]}});
    }
    out[kStageNames[i]] = {{"count", v.size()},
                           {"min_ns", min},
                           {"p50_ns", nearest_rank(v, 0.5)},
                           {"p90_ns", nearest_rank(v, 0.9)},
                           {"p99_ns", nearest_rank(v, 0.99)},
                           {"max_ns", max},
                           {"buckets", buckets}};
  }
  return out;
}

}  // namespace rhp::app
