# Refused: see the test that loads it.
arm:
  rt: {policy: warn, cpu: 1}
executive:
  lead_ms: 80
  replan_budget_ms: 250
  min_budget_ms: 15
  ask_ahead_budget_ms: 10
  poll_period_ms: 1
  max_candidates: 4
  table_in_cell: {x_m: 0.1, y_m: -0.05, yaw_rad: 0.5}
planner:
  threads: 2
  torch_threads: 1
  cpus: [0, 2]
