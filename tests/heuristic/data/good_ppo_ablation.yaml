# The ablation's settings: no baseline update, GAE advantages; every other key keeps its default.
ppo:
  iterations: 12
  baseline_update: false
  advantage: gae
  gae_lambda: 0.9
  eval_task_seed: 4242
