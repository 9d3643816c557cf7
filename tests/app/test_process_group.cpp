// The process group of one process, and the exact byte forms exchanged between ranks under
// mpirun (episode records, collection results, PPO roll-outs); mpi_test.sh runs the ranks
// themselves.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "rhp/app/agents.h"
#include "rhp/app/collect_exchange.h"
#include "rhp/app/evaluation.h"
#include "rhp/app/ppo_exchange.h"
#include "rhp/app/process_group.h"

namespace rhp::app {
namespace {

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

TEST(ProcessGroup, OneProcessIsTheWholeGroup) {
  ProcessGroup& group = process_group();
  EXPECT_EQ(group.rank(), 0);
  EXPECT_EQ(group.size(), 1);
  EXPECT_TRUE(group.primary());
  EXPECT_EQ(group.gather("abc"), std::vector<std::string>{"abc"});
  EXPECT_EQ(group.broadcast("xyz"), "xyz");
  group.barrier();
  EXPECT_EQ(threads_per_process(3), 3);
  EXPECT_GE(threads_per_process(0), 1);
}

TEST(ProcessGroup, ByteReaderRefusesShortMessages) {
  ByteWriter out;
  out.put<double>(1.5);
  out.put_string("hello");
  std::string bytes = out.bytes();
  ByteReader whole(bytes);
  EXPECT_EQ(whole.get<double>(), 1.5);
  EXPECT_EQ(whole.get_string(), "hello");
  EXPECT_TRUE(whole.at_end());
  bytes.pop_back();
  ByteReader cut(bytes);
  cut.get<double>();
  EXPECT_THROW(cut.get_string(), std::runtime_error);
}

TEST(ProcessGroup, EpisodeRecordsRoundTripExactly) {
  EvalOptions options;
  options.tasks = 3;
  options.seed = 11;
  options.threads = 1;
  options.progress = false;
  std::vector<EpisodeRecord> records =
      run_evaluation(options, make_agent_factory(AgentChoice{}, options.sim)).episodes;
  ASSERT_EQ(records.size(), 3u);
  records[1].total_reward = 0.1 + 0.2;  // not a short decimal
  records[1].efficiency = std::nextafter(0.5, 1.0);
  records[2].decision_ms.push_back(std::numeric_limits<double>::denorm_min());
  records[2].target_dropped = true;
  records[2].objects_off_edge = 2;
  records[2].objects_tipped = 1;
  const std::vector<EpisodeRecord> back = decode_episode_records(encode_episode_records(records));
  ASSERT_EQ(back.size(), records.size());
  for (std::size_t i = 0; i < records.size(); ++i) {
    EXPECT_EQ(back[i].task, records[i].task) << i;
    EXPECT_EQ(back[i].outcome, records[i].outcome) << i;
    EXPECT_EQ(back[i].actions, records[i].actions) << i;
    EXPECT_EQ(back[i].objects, records[i].objects) << i;
    EXPECT_TRUE(same_bits(back[i].efficiency, records[i].efficiency)) << i;
    EXPECT_EQ(back[i].clipped_actions, records[i].clipped_actions) << i;
    EXPECT_TRUE(same_bits(back[i].total_reward, records[i].total_reward)) << i;
    EXPECT_EQ(back[i].target_dropped, records[i].target_dropped) << i;
    EXPECT_EQ(back[i].objects_off_edge, records[i].objects_off_edge) << i;
    EXPECT_EQ(back[i].objects_tipped, records[i].objects_tipped) << i;
    ASSERT_EQ(back[i].decision_ms.size(), records[i].decision_ms.size()) << i;
    for (std::size_t d = 0; d < records[i].decision_ms.size(); ++d)
      EXPECT_TRUE(same_bits(back[i].decision_ms[d], records[i].decision_ms[d])) << i << " " << d;
  }
  const EvalSummary a = summarise(records);
  const EvalSummary b = summarise(back);
  EXPECT_EQ(a.to_json().dump(), b.to_json().dump());
  std::string cut = encode_episode_records(records);
  cut.resize(cut.size() / 2);
  EXPECT_THROW(decode_episode_records(cut), std::runtime_error);
}

TEST(ProcessGroup, CollectResultsRoundTrip) {
  heuristic::CollectRunResults results;
  results.tasks = {{4, true, 0.1 + 0.2, 17, 250}, {5, false, 3.0, 0, 300}};
  results.files = {"demos_3_0000004_0000005.rhpdemo"};
  results.failures = {{6, "geometry error"}};
  const heuristic::CollectRunResults back = decode_collect_results(encode_collect_results(results));
  ASSERT_EQ(back.tasks.size(), 2u);
  EXPECT_EQ(back.tasks[0].index, 4);
  EXPECT_TRUE(back.tasks[0].solved);
  EXPECT_TRUE(same_bits(back.tasks[0].planning_s, 0.1 + 0.2));
  EXPECT_EQ(back.tasks[0].steps, 17);
  EXPECT_EQ(back.tasks[1].expansions, 300);
  EXPECT_FALSE(back.tasks[1].solved);
  EXPECT_EQ(back.files, results.files);
  ASSERT_EQ(back.failures.size(), 1u);
  EXPECT_EQ(back.failures[0].index, 6);
  EXPECT_EQ(back.failures[0].error, "geometry error");
}

TEST(ProcessGroup, PolicyEpisodesRoundTripExactly) {
  heuristic::PolicyEpisode e;
  e.task_index = 12;
  e.objects = 3;
  e.outcome = sim::Outcome::kDropped;
  e.actions_taken = 1;
  e.total_reward = 0.1 + 0.2;
  sim::SceneState before;
  before.region_x = 0.123456789;
  before.gripper.x = -0.05;
  before.gripper.grasped = 1;
  before.gripper.jaw_closed = true;
  sim::SceneObject box;
  box.x = 0.01;
  box.yaw = std::nextafter(1.0, 2.0);
  box.is_target = true;
  box.id = 7;
  before.objects = {box, box};
  before.objects[1].shape = sim::ShapeKind::kCylinder;
  before.objects[1].dropped = true;
  sim::SceneState after = before;
  after.objects.pop_back();
  e.states = {before, after};
  e.actions = {{0.25, -0.5, 1.0 / 3.0, 0.0}};
  e.primitives = {-1};
  e.rewards = {-1.01};
  const std::vector<heuristic::PolicyEpisode> back =
      decode_policy_episodes(encode_policy_episodes({e, heuristic::PolicyEpisode{}}));
  ASSERT_EQ(back.size(), 2u);
  const heuristic::PolicyEpisode& b = back[0];
  EXPECT_EQ(b.task_index, 12);
  EXPECT_EQ(b.objects, 3);
  EXPECT_EQ(b.outcome, sim::Outcome::kDropped);
  EXPECT_EQ(b.actions_taken, 1);
  EXPECT_TRUE(same_bits(b.total_reward, e.total_reward));
  ASSERT_EQ(b.states.size(), 2u);
  EXPECT_TRUE(same_bits(b.states[0].region_x, before.region_x));
  EXPECT_EQ(b.states[0].gripper.grasped, 1);
  EXPECT_TRUE(b.states[0].gripper.jaw_closed);
  ASSERT_EQ(b.states[0].objects.size(), 2u);
  EXPECT_EQ(b.states[0].objects[1].shape, sim::ShapeKind::kCylinder);
  EXPECT_TRUE(b.states[0].objects[1].dropped);
  EXPECT_TRUE(same_bits(b.states[0].objects[0].yaw, box.yaw));
  EXPECT_EQ(b.states[0].objects[0].id, 7);
  EXPECT_EQ(b.states[1].objects.size(), 1u);
  EXPECT_EQ(b.actions, e.actions);
  EXPECT_EQ(b.primitives, e.primitives);
  EXPECT_EQ(b.rewards, e.rewards);
  EXPECT_TRUE(back[1].states.empty());
}

TEST(ProcessGroup, OneProcessPartitionIsTheWholeCollection) {
  const heuristic::CollectPartition partition = collect_partition(process_group());
  EXPECT_EQ(partition.part, 0);
  EXPECT_EQ(partition.parts, 1);
  EXPECT_TRUE(partition.write_summary);
  heuristic::CollectRunResults mine;
  mine.tasks = {{1, true, 1.0, 3, 10}};
  EXPECT_EQ(partition.exchange(mine).tasks.size(), 1u);
}

}  // namespace
}  // namespace rhp::app
