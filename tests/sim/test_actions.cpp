#include <gtest/gtest.h>

#include <map>
#include <set>

#include "rhp/sim/action.h"
#include "rhp/sim/episode.h"

namespace rhp::sim {
namespace {

TEST(DiscreteActions, PrimitivesAreTheConfiguredSteps) {
  ActionSpaceConfig config;
  config.discrete_step = 0.05;
  config.discrete_long_step = 0.0;  // short steps only
  const auto space = make_action_space(ActionSpaceKind::kDiscrete, config);
  ASSERT_EQ(space->primitive_count(), 12);
  std::set<std::string> names;
  int translations = 0;
  for (int i = 0; i < space->primitive_count(); ++i) {
    names.insert(space->primitive_name(i));
    const Action a = space->primitive(i);
    const double length = std::hypot(a.dx, a.dy);
    if (length > 0.0) {
      ++translations;
      EXPECT_NEAR(length, 0.05, 1e-12) << space->primitive_name(i);
    }
  }
  EXPECT_EQ(translations, 8);
  EXPECT_EQ(names.size(), 12u);
  EXPECT_EQ(space->primitive(11).jaw, JawCommand::kClose);
  EXPECT_THROW((void)space->primitive(12), std::out_of_range);
  EXPECT_THROW((void)space->primitive(-1), std::out_of_range);
  EXPECT_THROW((void)space->from_vector({0, 0, 0, 0}, nullptr), std::logic_error);
}

TEST(DiscreteActions, LongStepsAddEightTranslationsInTheSameDirections) {
  ActionSpaceConfig config;
  config.discrete_step = 0.03;
  config.discrete_long_step = 0.1;
  const auto space = make_action_space(ActionSpaceKind::kDiscrete, config);
  ASSERT_EQ(space->primitive_count(), 20);
  std::map<std::string, Action> by_name;
  int short_steps = 0, long_steps = 0;
  for (int i = 0; i < space->primitive_count(); ++i) {
    const Action a = space->primitive(i);
    by_name[space->primitive_name(i)] = a;
    const double length = std::hypot(a.dx, a.dy);
    if (std::abs(length - 0.03) < 1e-12) ++short_steps;
    if (std::abs(length - 0.1) < 1e-12) ++long_steps;
  }
  EXPECT_EQ(by_name.size(), 20u) << "names are unique";
  EXPECT_EQ(short_steps, 8);
  EXPECT_EQ(long_steps, 8);
  // Each long step goes the way of its short namesake.
  for (const char* name : {"forward", "back", "left", "right", "forward-left", "back-right"}) {
    const Action s = by_name.at(name);
    const Action l = by_name.at(std::string(name) + "-long");
    EXPECT_NEAR(l.dx, s.dx / 0.03 * 0.1, 1e-12) << name;
    EXPECT_NEAR(l.dy, s.dy / 0.03 * 0.1, 1e-12) << name;
  }
  EXPECT_DOUBLE_EQ(space->upper_bound()[0], 0.1) << "bounds span the long steps";
  // Clipping picks the nearer length.
  Action far_ahead{0.09, 0.0, 0.0, JawCommand::kKeep};
  EXPECT_TRUE(space->clip(far_ahead));
  EXPECT_DOUBLE_EQ(far_ahead.dx, 0.1);
  Action near_ahead{0.035, 0.0, 0.0, JawCommand::kKeep};
  EXPECT_TRUE(space->clip(near_ahead));
  EXPECT_DOUBLE_EQ(near_ahead.dx, 0.03);
}

TEST(DiscreteActions, ClipReplacesAnArbitraryActionByTheNearestPrimitive) {
  const auto space = make_action_space(ActionSpaceKind::kDiscrete, ActionSpaceConfig{});
  Action forward = space->primitive(0);
  EXPECT_FALSE(space->clip(forward));
  Action almost_left{0.01, 0.2, 0.0, JawCommand::kKeep};
  EXPECT_TRUE(space->clip(almost_left));
  int index = -1;
  for (int i = 0; i < space->primitive_count(); ++i)
    if (space->primitive(i) == almost_left) index = i;
  ASSERT_GE(index, 0);
  EXPECT_EQ(space->primitive_name(index), "left-long") << "20 cm to the left: the long step";
}

TEST(ContinuousActions, OutOfBoundsComponentsAreClippedAndReported) {
  ActionSpaceConfig config;
  config.continuous_max_translation = 0.15;
  config.continuous_max_rotation = 0.5;
  const auto space = make_action_space(ActionSpaceKind::kContinuous, config);
  bool clipped = true;
  Action a = space->from_vector({0.1, -0.1, 0.2, 0.0}, &clipped);
  EXPECT_FALSE(clipped);
  EXPECT_EQ(a, (Action{0.1, -0.1, 0.2, JawCommand::kKeep}));
  a = space->from_vector({0.4, -0.3, -2.0, 5.0}, &clipped);
  EXPECT_TRUE(clipped);
  EXPECT_EQ(a, (Action{0.15, -0.15, -0.5, JawCommand::kClose}));
  a = space->from_vector({std::nan(""), 0.0, 0.0, -0.9}, &clipped);
  EXPECT_TRUE(clipped) << "a non-finite component counts as out of bounds";
  EXPECT_EQ(a, (Action{0.0, 0.0, 0.0, JawCommand::kOpen}));
  a = space->from_vector({0.0, 0.0, 0.0, 0.2}, &clipped);
  EXPECT_EQ(a.jaw, JawCommand::kKeep) << "inside the jaw dead band";
}

TEST(ContinuousActions, EpisodeCountsClippedActions) {
  SimConfig config;
  Task t;
  ObjectSpec o;
  o.x = 0.1;
  t.objects.push_back(o);
  t.region_x = -0.2;
  t.gripper_x = -0.1;
  Episode episode(t, config, ActionSpaceKind::kContinuous);
  const StepResult inside = episode.step({0.05, 0.0, 0.0, JawCommand::kKeep});
  EXPECT_FALSE(inside.clipped);
  const StepResult outside = episode.step({0.0, 0.5, 0.0, JawCommand::kKeep});
  EXPECT_TRUE(outside.clipped);
  EXPECT_DOUBLE_EQ(outside.executed.dy, config.actions.continuous_max_translation);
  EXPECT_EQ(episode.clipped_actions(), 1);
}

TEST(ActionSpaceKind, ParsesBothNamesAndRejectsOthers) {
  EXPECT_EQ(parse_action_space_kind("discrete"), ActionSpaceKind::kDiscrete);
  EXPECT_EQ(parse_action_space_kind("continuous"), ActionSpaceKind::kContinuous);
  EXPECT_THROW(parse_action_space_kind("Discrete"), std::invalid_argument);
}

}  // namespace
}  // namespace rhp::sim
