# The settings of the shipped models (heuristic/models/*.model), read by tools/train_models.sh on
# top of the embedded defaults that config/training.yaml spells out. Only what differs is here.
imitation:
  epochs: 20
  patience: 4

ppo:
  episodes_per_iteration: 64  # a larger batch than the default: steadier updates
  eval_every: 5               # held-out evaluation every 5 iterations ...
  eval_tasks: 60              # ... on 60 tasks, to pick the shipped iteration
  eval_greedy: false          # the policy is judged as RHP uses it: by its samples
