#pragma once
// `rhp train ppo` over the ranks of a process group (process_group.h): the group's place in a
// shared training run (heuristic/learned/ppo.h) and the exchange of its roll-out episodes.

#include <string>
#include <vector>

#include "rhp/app/process_group.h"
#include "rhp/heuristic/learned/ppo.h"

namespace rhp::app {

/// part = rank, parts = size; the weights broadcast from rank 0 and the episodes gathered on it
/// through `group`, which must outlive the run.
heuristic::PpoPartition ppo_partition(ProcessGroup& group);

/// Episodes as bytes: every field, the numbers and scene records as their raw bytes (exact
/// between processes of one byte order). decode throws std::runtime_error for malformed bytes.
std::string encode_policy_episodes(const std::vector<heuristic::PolicyEpisode>& episodes);
std::vector<heuristic::PolicyEpisode> decode_policy_episodes(const std::string& bytes);

}  // namespace rhp::app
