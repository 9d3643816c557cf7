// The CellBridge and an operator on loopback (one process, separate participants and domain
// instances, unicast discovery): late joiners, commands in both directions of validity, the
// other topics. Each case has its own domain id.
#include <gtest/gtest.h>

#include <algorithm>

#include "dds_test_support.h"
#include "rhp/hal/dds/cell_bridge.h"

namespace rhp::hal::dds {
namespace {

using std::chrono::milliseconds;
using testing::loopback_settings;
using testing::take_at_least;
using testing::wait_until;

scene::SceneState scene_with_target_at(double x) {
  scene::SceneState scene;
  scene::SceneObject target;
  target.size_x = target.size_y = target.height = 0.05;
  target.x = x;
  target.is_target = true;
  target.id = 3;
  scene.objects.push_back(target);
  return scene;
}

TEST(DdsBridge, LateJoinerGetsOnlyTheCurrentScene) {
  CellBridge bridge(loopback_settings(181));
  for (int i = 1; i <= 3; ++i) {
    const DdsResult r = bridge.publish_scene(1000 * i, scene_with_target_at(0.01 * i));
    ASSERT_TRUE(r.ok()) << r.message;
  }
  // The operator joins after the three scenes were published.
  Participant late(loopback_settings(181));
  Subscription<SceneSample> scenes(late);
  const auto samples = take_at_least(scenes, 1, milliseconds(5000));
  ASSERT_EQ(samples.size(), 1U) << "no scene reached the late joiner";
  // Anything more than the current scene would arrive together with it.
  std::this_thread::sleep_for(milliseconds(200));
  EXPECT_TRUE(scenes.take().samples.empty());
  EXPECT_EQ(samples[0].sequence, 3U);
  EXPECT_EQ(samples[0].stamp_ns, 3000);
  EXPECT_EQ(samples[0].cell_id, "cell-1");
  ASSERT_EQ(samples[0].scene.objects.size(), 1U);
  EXPECT_DOUBLE_EQ(samples[0].scene.objects[0].x, 0.03);
}

TEST(DdsBridge, CommandsAreValidatedAndBadOnesReportedWithAReason) {
  CellBridge bridge(loopback_settings(182));
  Participant operator_side(loopback_settings(182));
  Publication<CommandSample> commands(operator_side);
  ASSERT_TRUE(wait_until([&] { return commands.writer().matched_readers() == 1; }));

  const CommandSample start{"cell-1", "operator", 1, 10, CommandKind::kStart, 0.1, 0.05, 0.06};
  const CommandSample wrong_cell{"cell-9", "operator", 2, 11, CommandKind::kStop, 0, 0, 0};
  const CommandSample outside{"cell-1", "operator", 3, 12, CommandKind::kStart, 2.0, 0.0, 0.06};
  const CommandSample pause{"cell-1", "operator", 4, 13, CommandKind::kPause, 0, 0, 0};
  for (const auto& c : {start, wrong_cell, outside, pause}) {
    const DdsResult r = commands.publish(c);
    ASSERT_TRUE(r.ok()) << r.message;
  }
  std::vector<ReceivedCommand> received;
  ASSERT_TRUE(wait_until([&] {
    if (bridge.wait_for_command(10'000'000)) {
      for (auto& c : bridge.take_commands()) received.push_back(std::move(c));
    }
    return received.size() >= 4;
  }));
  ASSERT_EQ(received.size(), 4U);
  std::sort(received.begin(), received.end(), [](const auto& a, const auto& b) {
    return a.command.command_id < b.command.command_id;
  });
  EXPECT_TRUE(received[0].accepted) << received[0].rejection;
  EXPECT_EQ(received[0].command.kind, CommandKind::kStart);
  EXPECT_DOUBLE_EQ(received[0].command.region_radius, 0.06);
  EXPECT_FALSE(received[1].accepted);
  EXPECT_NE(received[1].rejection.find("cell-9"), std::string::npos) << received[1].rejection;
  EXPECT_FALSE(received[2].accepted);
  EXPECT_NE(received[2].rejection.find("centre"), std::string::npos) << received[2].rejection;
  EXPECT_TRUE(received[3].accepted) << received[3].rejection;
  EXPECT_EQ(received[3].command.kind, CommandKind::kPause);
}

TEST(DdsBridge, DecisionTelemetryAndHealthReachASubscriber) {
  CellBridge bridge(loopback_settings(183, "cell-3"));
  Participant observer(loopback_settings(183));
  Subscription<DecisionSample> decisions(observer);
  Subscription<HealthSample> health(observer);
  Subscription<TelemetrySample> telemetry(observer);
  ASSERT_TRUE(wait_until([&] {
    return decisions.reader().matched_writers() == 1 && health.reader().matched_writers() == 1 &&
           telemetry.reader().matched_writers() == 1;
  }));
  // Volatile topics: a sample written before the writer has matched the reader is not sent.
  ASSERT_TRUE(wait_until([&] {
    return bridge.matched_readers(TopicKind::kDecision) == 1 &&
           bridge.matched_readers(TopicKind::kTelemetry) == 1;
  }));

  DecisionSample decision;
  decision.request_id = 5;
  decision.action = {0.02, 0.0, 0.1, scene::JawCommand::kOpen};
  decision.score = 0.75;
  decision.rollouts = 16;
  decision.predicted = {scene_with_target_at(0.1), scene_with_target_at(0.12)};
  ASSERT_TRUE(bridge.publish_decision(decision).ok());
  ASSERT_TRUE(bridge.publish_decision(decision).ok());
  ASSERT_TRUE(bridge.publish_health({"", "planner", 7, 0, HealthLevel::kWarn, "late"}).ok());
  TelemetrySample sample;
  sample.joints = {{"elbow", 1.0, 0.1, 1.1, 0x0637, "operation enabled", false}};
  // Best effort: publish until one arrives (the first may precede the reader's match).
  std::vector<TelemetrySample> got_telemetry;
  ASSERT_TRUE(wait_until([&] {
    (void)bridge.publish_telemetry(sample);
    for (auto& t : telemetry.take().samples) got_telemetry.push_back(std::move(t));
    return !got_telemetry.empty();
  }));
  EXPECT_EQ(got_telemetry[0].cell_id, "cell-3");
  EXPECT_EQ(got_telemetry[0].joints.at(0).name, "elbow");

  const auto got_decisions = take_at_least(decisions, 2, milliseconds(3000));
  ASSERT_EQ(got_decisions.size(), 2U);
  EXPECT_EQ(got_decisions[0].sequence, 1U);
  EXPECT_EQ(got_decisions[1].sequence, 2U) << "the bridge numbers each topic's samples";
  EXPECT_EQ(got_decisions[1].cell_id, "cell-3");
  EXPECT_EQ(got_decisions[1].rollouts, 16);
  ASSERT_EQ(got_decisions[1].predicted.size(), 2U);
  EXPECT_DOUBLE_EQ(got_decisions[1].predicted[1].objects.at(0).x, 0.12);
  const auto got_health = take_at_least(health, 1, milliseconds(3000));
  ASSERT_EQ(got_health.size(), 1U);
  EXPECT_EQ(got_health[0].component, "planner");
  EXPECT_EQ(got_health[0].detail, "late");
}

TEST(DdsBridge, OverlongStringIsAnErrorValueNotAWrite) {
  CellBridge bridge(loopback_settings(184));
  HealthSample health{"", std::string(100, 'c'), 0, 0, HealthLevel::kOk, ""};
  const DdsResult r = bridge.publish_health(health);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.message.find("component"), std::string::npos) << r.message;
}

}  // namespace
}  // namespace rhp::hal::dds

namespace rhp::hal::dds {
namespace {

TEST(DdsBridge, CApiFailureNamesTheCallAndItsReason) {
  DdsSettings settings = testing::loopback_settings(185);
  settings.network_interface = "nosuch0";
  try {
    Participant participant(settings);
    FAIL() << "a participant on a missing interface was created";
  } catch (const DdsError& e) {
    EXPECT_LT(e.code(), 0);
    EXPECT_NE(std::string(e.what()).find("dds_create_domain"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(dds_strretcode(e.code())), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rhp::hal::dds

namespace rhp::hal::dds {
namespace {

TEST(DdsBridge, LateJoinerGetsTheLatestHealthOfEachComponent) {
  CellBridge bridge(testing::loopback_settings(180));
  ASSERT_TRUE(bridge.publish_health({"", "planner", 1, 0, HealthLevel::kOk, "first"}).ok());
  ASSERT_TRUE(bridge.publish_health({"", "planner", 2, 0, HealthLevel::kError, "stalled"}).ok());
  ASSERT_TRUE(bridge.publish_health({"", "drives", 3, 0, HealthLevel::kOk, ""}).ok());
  Participant late(testing::loopback_settings(180));
  Subscription<HealthSample> health(late);
  auto samples = testing::take_at_least(health, 2, std::chrono::milliseconds(5000));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  for (auto& s : health.take().samples) samples.push_back(std::move(s));
  ASSERT_EQ(samples.size(), 2U) << "one sample per component (key cell_id + component)";
  std::sort(samples.begin(), samples.end(),
            [](const auto& a, const auto& b) { return a.component < b.component; });
  EXPECT_EQ(samples[0].component, "drives");
  EXPECT_EQ(samples[1].component, "planner");
  EXPECT_EQ(samples[1].level, HealthLevel::kError);
  EXPECT_EQ(samples[1].detail, "stalled");
}

}  // namespace
}  // namespace rhp::hal::dds
