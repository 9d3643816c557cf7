#pragma once
// Where an executed action's latency goes, stage by stage, from the camera frame its decision
// was planned on to the first setpoint of its trajectory (all stamps on the runtime clock, ns):
//
//   capture ──perception──> perceived ──to_executive──> observed ──to_request──> requested
//   requested ──queue──> search start ──search──> published ──to_first_setpoint──> first setpoint
//
//  - capture: the frame's capture stamp; perceived: perception finished with it (a source without
//    a camera has neither: the chain starts at `observed`);
//  - observed: the executive took the observation (scene source latest());
//  - requested: the executive asked the planner; queue and search: the planner's own times;
//  - published: the decision was delivered;
//  - first setpoint: the control thread began the action's trajectory. An ask-ahead decision is
//    published while the previous action still runs and waits for it to end: that wait is part
//    of to_first_setpoint and of the end-to-end latency, on purpose (it is what the arm sees).
//
// rhpd records one StageStamps per executed action (decision stream, type 2) and the histograms
// of every stage when the session closes (type 3): docs/session-format.md.

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace rhp::app {

struct StageStamps {
  std::uint64_t request_id = 0;
  std::optional<std::uint64_t> frame;  ///< the camera frame's sequence, if any
  std::optional<std::int64_t> capture_ns;
  std::optional<std::int64_t> perceived_ns;
  std::int64_t observed_ns = 0;
  std::int64_t requested_ns = 0;
  std::int64_t queue_ns = 0;   ///< duration
  std::int64_t search_ns = 0;  ///< duration
  std::int64_t published_ns = 0;
  std::int64_t first_setpoint_ns = 0;
  /// When the action's final setpoint was due (its planned end; 0: not known). Not a stage:
  /// what `rhp tune-budget SESSION` needs to move the recorded timeline to another budget.
  std::int64_t action_end_ns = 0;
};

/// The stages in chain order, as named in the JSON and the histograms.
inline constexpr std::array<const char*, 7> kStageNames = {
    "perception", "to_executive",      "to_request", "queue",
    "search",     "to_first_setpoint", "end_to_end"};

/// Each stage's duration (ns) in kStageNames order; nullopt where a stamp is missing
/// (perception and to_executive without a camera frame). end_to_end runs from the capture (or
/// the observation, without a frame) to the first setpoint.
[[nodiscard]] std::array<std::optional<std::int64_t>, kStageNames.size()> stage_durations(
    const StageStamps& s);

/// The stamps and the durations as one JSON object ("stamps" and "durations_ns").
[[nodiscard]] nlohmann::json stage_json(const StageStamps& s);

/// Durations of every stage over a session: count, min, p50, p90, p99, max (ns) and a histogram of
/// power-of-two buckets (bucket k > 0 counts durations in [2^k, 2^(k+1)) ns, bucket 0 those
/// below 2 ns, a negative one included).
class StageHistograms {
 public:
  void add(const StageStamps& s);
  [[nodiscard]] std::size_t count(std::size_t stage) const { return samples_[stage].size(); }
  /// Nearest-rank quantile of a stage's durations (ns); 0 with no sample.
  [[nodiscard]] std::int64_t quantile_ns(std::size_t stage, double q) const;
  [[nodiscard]] nlohmann::json summary() const;

 private:
  std::array<std::vector<std::int64_t>, kStageNames.size()> samples_;
};

}  // namespace rhp::app
