#include "rhp/app/collect_exchange.h"

#include <cstdint>
#include <utility>
#include <vector>

namespace rhp::app {

std::string encode_collect_results(const heuristic::CollectRunResults& results) {
  ByteWriter out;
  out.put<std::uint64_t>(results.tasks.size());
  for (const heuristic::CollectTaskResult& t : results.tasks) {
    out.put<std::int32_t>(t.index);
    out.put<std::uint8_t>(t.solved ? 1 : 0);
    out.put<double>(t.planning_s);
    out.put<std::int32_t>(t.steps);
    out.put<std::int32_t>(t.expansions);
  }
  out.put<std::uint64_t>(results.files.size());
  for (const std::string& file : results.files) out.put_string(file);
  out.put<std::uint64_t>(results.failures.size());
  for (const heuristic::CollectFailure& f : results.failures) {
    out.put<std::int32_t>(f.index);
    out.put_string(f.error);
  }
  return out.bytes();
}

heuristic::CollectRunResults decode_collect_results(const std::string& bytes) {
  ByteReader in(bytes);
  heuristic::CollectRunResults results;
  results.tasks.resize(in.get<std::uint64_t>());
  for (heuristic::CollectTaskResult& t : results.tasks) {
    t.index = in.get<std::int32_t>();
    t.solved = in.get<std::uint8_t>() != 0;
    t.planning_s = in.get<double>();
    t.steps = in.get<std::int32_t>();
    t.expansions = in.get<std::int32_t>();
  }
  results.files.resize(in.get<std::uint64_t>());
  for (std::string& file : results.files) file = in.get_string();
  results.failures.resize(in.get<std::uint64_t>());
  for (heuristic::CollectFailure& f : results.failures) {
    f.index = in.get<std::int32_t>();
    f.error = in.get_string();
  }
  if (!in.at_end()) throw std::runtime_error("collect result exchange: trailing bytes");
  return results;
}

heuristic::CollectPartition collect_partition(ProcessGroup& group) {
  heuristic::CollectPartition partition;
  partition.part = group.rank();
  partition.parts = group.size();
  partition.write_summary = group.primary();
  partition.barrier = [&group]() { group.barrier(); };
  partition.exchange = [&group](const heuristic::CollectRunResults& mine) {
    std::string merged;
    if (const std::vector<std::string> shares = group.gather(encode_collect_results(mine));
        group.primary()) {
      heuristic::CollectRunResults all;
      for (const std::string& share : shares) {
        heuristic::CollectRunResults part = decode_collect_results(share);
        for (auto& t : part.tasks) all.tasks.push_back(t);
        for (auto& f : part.files) all.files.push_back(std::move(f));
        for (auto& f : part.failures) all.failures.push_back(std::move(f));
      }
      merged = encode_collect_results(all);
    }
    return decode_collect_results(group.broadcast(merged));
  };
  return partition;
}

}  // namespace rhp::app
