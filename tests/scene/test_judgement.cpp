// The success/drop judgement on an observed scene (no simulation involved).
#include <gtest/gtest.h>

#include "rhp/scene/judgement.h"

namespace rhp::scene {
namespace {

SceneObject upright(std::int32_t id, double x, double y, bool target = false) {
  SceneObject o;
  o.id = id;
  o.size_x = o.size_y = 0.04;
  o.height = 0.05;
  o.x = x;
  o.y = y;
  o.z = o.height / 2.0;
  o.is_target = target;
  return o;
}

/// A 0.6 m table, region of radius 5 cm at (0.15, 0.1), target at the origin, one clutter object.
SceneState scene_with_target_at(double x, double y) {
  SceneState s;
  s.region_x = 0.15;
  s.region_y = 0.1;
  s.region_radius = 0.05;
  s.objects = {upright(7, x, y, true), upright(3, -0.1, -0.1)};
  return s;
}

const JudgementRules kRules{0.02, 35};

TEST(Judgement, TargetOutsideTheRegionIsRunning) {
  EXPECT_EQ(judge_scene(scene_with_target_at(0.0, 0.0), 3, kRules), Outcome::kRunning);
}

TEST(Judgement, TargetCentreInsideTheRegionIsSuccessBoundaryIncluded) {
  EXPECT_EQ(judge_scene(scene_with_target_at(0.16, 0.11), 3, kRules), Outcome::kSuccess);
  // Exactly on the rim (distance == radius, binary-exact numbers) counts as inside.
  SceneState rim = scene_with_target_at(0.1875, 0.125);
  rim.region_x = 0.125;
  rim.region_y = 0.125;
  rim.region_radius = 0.0625;
  EXPECT_EQ(judge_scene(rim, 3, kRules), Outcome::kSuccess);
  rim.objects[0].x = 0.1876;
  EXPECT_EQ(judge_scene(rim, 3, kRules), Outcome::kRunning);
}

TEST(Judgement, AClutterObjectOffTheEdgeIsADropEvenWithTheTargetInTheRegion) {
  SceneState s = scene_with_target_at(0.15, 0.1);
  s.objects[1].x = 0.3001;  // centre past the table's edge at +0.3 m
  EXPECT_TRUE(object_dropped(s, 1, kRules.drop_depth));
  EXPECT_EQ(judge_scene(s, 3, kRules), Outcome::kDropped);
  s.objects[1].x = 0.3;  // on the edge: still on the table
  EXPECT_EQ(judge_scene(s, 3, kRules), Outcome::kSuccess);
}

TEST(Judgement, AnObjectSunkBelowItsRestHeightIsDropped) {
  SceneState s = scene_with_target_at(0.0, 0.0);
  s.objects[1].z = 0.025 - 0.021;  // more than drop_depth below its upright rest height
  EXPECT_EQ(judge_scene(s, 3, kRules), Outcome::kDropped);
  s.objects[1].z = 0.025 - 0.019;  // tilted a little, not fallen
  EXPECT_EQ(judge_scene(s, 3, kRules), Outcome::kRunning);
}

TEST(Judgement, TheObserversDropFlagCounts) {
  SceneState s = scene_with_target_at(0.0, 0.0);
  s.objects[1].dropped = true;
  EXPECT_EQ(judge_scene(s, 0, kRules), Outcome::kDropped);
}

TEST(Judgement, TimeoutAfterMaxActionsUnlessSolved) {
  EXPECT_EQ(judge_scene(scene_with_target_at(0.0, 0.0), 35, kRules), Outcome::kTimeout);
  EXPECT_EQ(judge_scene(scene_with_target_at(0.0, 0.0), 34, kRules), Outcome::kRunning);
  EXPECT_EQ(judge_scene(scene_with_target_at(0.15, 0.1), 35, kRules), Outcome::kSuccess);
}

TEST(Judgement, EmptyScenesAndBadIndicesAreNotJudged) {
  EXPECT_EQ(judge_scene(SceneState{}, 40, kRules), Outcome::kRunning);
  EXPECT_FALSE(object_dropped(scene_with_target_at(0.0, 0.0), 5, kRules.drop_depth));
  EXPECT_FALSE(object_dropped(scene_with_target_at(0.0, 0.0), -1, kRules.drop_depth));
}

TEST(Scene, SameObjectsComparesIdentityAndShapeNotPose) {
  const SceneState a = scene_with_target_at(0.0, 0.0);
  SceneState b = scene_with_target_at(0.1, -0.1);
  EXPECT_TRUE(same_objects(a, b));
  b.objects[1].id = 4;
  EXPECT_FALSE(same_objects(a, b));
  b = a;
  b.objects.pop_back();
  EXPECT_FALSE(same_objects(a, b));
}

}  // namespace
}  // namespace rhp::scene
