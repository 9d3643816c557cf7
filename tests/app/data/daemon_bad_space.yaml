planner:
  action_space: hybrid
