daemon:
  socket: /tmp/rhpd-test.sock
  log_level: debug
  safe_stop_timeout_s: 3
  loop_stall_ms: 200
  task_seed: 7
planner:
  action_space: discrete
  budget_ms: 40
  rollouts: 16
  horizon: 3
  threads: 2
