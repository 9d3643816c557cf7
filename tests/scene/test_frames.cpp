// Frame conversions of the scene vocabulary: compose/relative, the table placement in the cell,
// and the one tool-frame -> cell-frame conversion of an action.
#include <gtest/gtest.h>

#include <cmath>

#include "rhp/scene/action.h"
#include "rhp/scene/frames.h"

namespace rhp::scene {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTol = 1e-12;

void expect_pose_near(const PlanarPose& actual, const PlanarPose& expected) {
  EXPECT_NEAR(actual.x, expected.x, kTol);
  EXPECT_NEAR(actual.y, expected.y, kTol);
  EXPECT_NEAR(actual.yaw, expected.yaw, kTol);
}

TEST(Frames, ComposeRotatesTheLocalOffsetByTheFrameYaw) {
  // A frame at (1, 2) turned by +90 deg: its x axis is the parent's +y, its y axis the parent's -x.
  const PlanarPose frame{1.0, 2.0, kPi / 2.0};
  expect_pose_near(compose(frame, {0.5, 0.0, 0.0}), {1.0, 2.5, kPi / 2.0});
  expect_pose_near(compose(frame, {0.0, 0.5, 0.25}), {0.5, 2.0, kPi / 2.0 + 0.25});
}

TEST(Frames, RelativeUndoesCompose) {
  const PlanarPose frame{-0.3, 0.7, 2.2};
  const PlanarPose local{0.12, -0.05, -0.4};
  expect_pose_near(relative(frame, compose(frame, local)), local);
  const PlanarPose global{0.4, -0.1, 1.0};
  expect_pose_near(compose(frame, relative(frame, global)), global);
}

TEST(Frames, YawIsNotWrapped) {
  // A turn's direction must survive the conversion: 3 rad + 1 rad stays 4 rad, not 4 - 2 pi.
  const PlanarPose p = compose({0.0, 0.0, 3.0}, {0.0, 0.0, 1.0});
  EXPECT_NEAR(p.yaw, 4.0, kTol);
  EXPECT_NEAR(wrap_angle(p.yaw), 4.0 - 2.0 * kPi, kTol);
  EXPECT_NEAR(wrap_angle(kPi), kPi, kTol);  // (-pi, pi]: +pi stays
  EXPECT_NEAR(wrap_angle(-kPi), kPi, kTol);
}

TEST(Frames, IdentityPlacementKeepsTablePoses) {
  const TablePlacement identity;
  const PlanarPose p{0.1, -0.2, 0.3};
  expect_pose_near(identity.to_cell(p), p);
  expect_pose_near(identity.to_table(p), p);
}

TEST(Frames, TablePlacementMovesPosesIntoTheCellAndBack) {
  // Table centre at (0.2, -0.5) in the cell, turned by -90 deg: the table's +x is the cell's -y.
  const TablePlacement placement{{0.2, -0.5, -kPi / 2.0}};
  const PlanarPose in_table{0.1, 0.0, 0.0};
  const PlanarPose in_cell = placement.to_cell(in_table);
  expect_pose_near(in_cell, {0.2, -0.6, -kPi / 2.0});
  expect_pose_near(placement.to_table(in_cell), in_table);
}

TEST(Action, ToolFrameActionBecomesAnAbsoluteCellTarget) {
  // The tool faces +y of the cell (yaw 90 deg): "forward 10 cm, left 5 cm" moves it to +y and -x.
  const PlanarPose tool_in_cell{0.1, 0.2, kPi / 2.0};
  const ToolAction action{0.10, 0.05, -0.3, JawCommand::kClose};
  const CellAction cell = to_cell_action(tool_in_cell, action);
  expect_pose_near(cell.target, {0.05, 0.30, kPi / 2.0 - 0.3});
  EXPECT_EQ(cell.jaw, JawCommand::kClose);
}

TEST(Action, ConversionCommutesWithTheTablePlacement) {
  // Converting in the table frame and then placing the target in the cell gives the same target
  // as placing the tool first: the executive may do either.
  const TablePlacement placement{{0.05, -0.4, 0.7}};
  const PlanarPose tool_in_table{-0.1, 0.15, -1.2};
  const ToolAction action{0.08, -0.02, 0.4, JawCommand::kKeep};
  const PlanarPose a = placement.to_cell(to_cell_action(tool_in_table, action).target);
  const PlanarPose b = to_cell_action(placement.to_cell(tool_in_table), action).target;
  expect_pose_near(a, b);
}

TEST(Action, NamesOfJawCommandsAndActions) {
  EXPECT_STREQ(to_string(JawCommand::kOpen), "open");
  EXPECT_STREQ(to_string(JawCommand::kClose), "close");
  EXPECT_STREQ(to_string(JawCommand::kKeep), "keep");
  EXPECT_EQ(to_string(ToolAction{0.03, 0.0, 0.0, JawCommand::kClose}),
            "move(dx=0.03 dy=0 dyaw=0)+close");
}

}  // namespace
}  // namespace rhp::scene
