planner:
  budget_ms: 0.5
