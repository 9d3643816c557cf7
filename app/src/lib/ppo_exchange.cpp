#include "rhp/app/ppo_exchange.h"

#include <cstdint>
#include <stdexcept>

namespace rhp::app {
namespace {

void put_scene(ByteWriter& out, const sim::SceneState& s) {
  for (double v : {s.table_size_x, s.table_size_y, s.region_x, s.region_y, s.region_radius,
                   s.finger_length, s.finger_width, s.jaw_open_gap})
    out.put<double>(v);
  out.put(s.gripper);
  out.put_vector(s.objects);
}

sim::SceneState get_scene(ByteReader& in) {
  sim::SceneState s;
  for (double* v : {&s.table_size_x, &s.table_size_y, &s.region_x, &s.region_y, &s.region_radius,
                    &s.finger_length, &s.finger_width, &s.jaw_open_gap})
    *v = in.get<double>();
  s.gripper = in.get<sim::GripperState>();
  s.objects = in.get_vector<sim::SceneObject>();
  return s;
}

}  // namespace

std::string encode_policy_episodes(const std::vector<heuristic::PolicyEpisode>& episodes) {
  ByteWriter out;
  out.put<std::uint64_t>(episodes.size());
  for (const heuristic::PolicyEpisode& e : episodes) {
    out.put<std::int32_t>(e.task_index);
    out.put<std::int32_t>(e.objects);
    out.put<std::int32_t>(static_cast<std::int32_t>(e.outcome));
    out.put<std::int32_t>(e.actions_taken);
    out.put<double>(e.total_reward);
    out.put<std::uint64_t>(e.states.size());
    for (const sim::SceneState& s : e.states) put_scene(out, s);
    out.put_vector(e.actions);
    out.put_vector(e.primitives);
    out.put_vector(e.rewards);
  }
  return out.bytes();
}

std::vector<heuristic::PolicyEpisode> decode_policy_episodes(const std::string& bytes) {
  ByteReader in(bytes);
  std::vector<heuristic::PolicyEpisode> episodes(in.get<std::uint64_t>());
  for (heuristic::PolicyEpisode& e : episodes) {
    e.task_index = in.get<std::int32_t>();
    e.objects = in.get<std::int32_t>();
    e.outcome = in.get_enum(sim::Outcome::kRunning, sim::Outcome::kTimeout,
                            "episode exchange: bad outcome");
    e.actions_taken = in.get<std::int32_t>();
    e.total_reward = in.get<double>();
    e.states.resize(in.get<std::uint64_t>());
    for (sim::SceneState& s : e.states) s = get_scene(in);
    e.actions = in.get_vector<sim::ContinuousVector>();
    e.primitives = in.get_vector<int>();
    e.rewards = in.get_vector<double>();
  }
  if (!in.at_end()) throw std::runtime_error("episode exchange: trailing bytes");
  return episodes;
}

heuristic::PpoPartition ppo_partition(ProcessGroup& group) {
  heuristic::PpoPartition partition;
  partition.part = group.rank();
  partition.parts = group.size();
  partition.broadcast = [&group](const std::string& message) { return group.broadcast(message); };
  partition.gather_episodes = [&group](const std::vector<heuristic::PolicyEpisode>& mine) {
    std::vector<std::vector<heuristic::PolicyEpisode>> all;
    for (const std::string& share : group.gather(encode_policy_episodes(mine)))
      all.push_back(decode_policy_episodes(share));
    return all;
  };
  return partition;
}

}  // namespace rhp::app
