ppo:
  task_seed: 5
  eval_task_seed: 5
