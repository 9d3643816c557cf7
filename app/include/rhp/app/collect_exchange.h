#pragma once
// `rhp collect` over the ranks of a process group (process_group.h): the group's place in a shared
// collection (heuristic/collect.h) and the exchange of its per-task results.

#include <string>

#include "rhp/app/process_group.h"
#include "rhp/heuristic/collect.h"

namespace rhp::app {

/// part = rank, parts = size; the barrier and the exchange through `group` (gathered on rank 0,
/// merged, sent to every rank); rank 0 writes collect_summary.json. `group` must outlive the
/// collection.
heuristic::CollectPartition collect_partition(ProcessGroup& group);

/// Results as bytes (numbers as their raw bytes); decode throws std::runtime_error for malformed
/// bytes.
std::string encode_collect_results(const heuristic::CollectRunResults& results);
heuristic::CollectRunResults decode_collect_results(const std::string& bytes);

}  // namespace rhp::app
