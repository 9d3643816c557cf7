#pragma once
// A hand-built task and a check shared by the demonstrator tests.

#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <vector>

#include "rhp/heuristic/rrt.h"
#include "rhp/sim/config.h"
#include "rhp/sim/task.h"

namespace rhp::heuristic::test_tasks {

/// A lone graspable box 25 cm from the region, the open jaw 10 cm behind it facing it.
inline sim::Task lone_target_task() {
  sim::Task task;
  task.seed = 0;
  task.index = 0;
  sim::ObjectSpec target;
  target.size_x = target.size_y = 0.04;
  target.height = 0.05;
  target.mass_kg = 0.1;
  target.x = 0.1;
  target.y = 0.0;
  task.objects.push_back(target);
  task.region_x = -0.15;
  task.region_y = 0.0;
  task.region_radius = 0.05;
  task.gripper_x = 0.2;
  task.gripper_y = 0.0;
  task.gripper_yaw = M_PI;
  return task;
}

/// The rewards and returns of a demonstration that ends at the goal: -0.01 per action, +1 at
/// the goal, G_t = r_t + gamma G_{t+1}.
inline void expect_rewards_of_a_success(const std::vector<DemoStep>& steps,
                                        const sim::RewardConfig& reward) {
  ASSERT_FALSE(steps.empty());
  EXPECT_DOUBLE_EQ(steps.back().reward, reward.success + reward.per_action);
  for (std::size_t k = 0; k + 1 < steps.size(); ++k) {
    EXPECT_DOUBLE_EQ(steps[k].reward, reward.per_action);
    EXPECT_NEAR(steps[k].return_to_go,
                steps[k].reward + reward.discount * steps[k + 1].return_to_go, 1e-12);
  }
}

}  // namespace rhp::heuristic::test_tasks
