rrt:
  max_expansions: 100
  goal_bias: 1.5
