# Training of the learned heuristic: the embedded defaults, spelled out (heuristic/training_config.h
# and heuristic/rrt.h document every key). `rhp collect` and `rhp train il` read this file with
# --training-config; every value is range-checked at load and unknown keys are refused.

# The kinodynamic RRT that solves tasks for demonstrations (`rhp collect`).
rrt:
  max_expansions: 1500        # propagated actions (World::execute calls) per task
  time_limit_s: 60.0          # wall time per task (s)
  goal_bias: 0.6              # probability of a goal-directed expansion (scripted-policy actions)
  goal_candidates: 3          # scripted-policy samples per goal-directed expansion
  random_candidates: 2        # uniform random actions per exploring expansion
  goal_revisit_penalty: 0.03  # progress score lost per earlier goal-directed expansion of a node
  target_weight: 1.0          # weighted configuration distance: target centre (m per m)
  tool_weight: 0.3            # ... tool position (m per m)
  yaw_weight_m_per_rad: 0.02  # ... tool yaw (m per rad)
  min_state_change_m: 0.002   # a child must move the tool or an object this far (m) ...
  min_state_change_rad: 0.02  # ... or turn something this much (rad)
  sample_edge_margin_m: 0.05  # sampled target centres stay this far inside the table edges (m)
  edge_check_margin_m: 0.0    # pre-checks count "off the table" this far inside the edge (m)

# Imitation learning on the demonstrations (`rhp train il`).
imitation:
  epochs: 40
  batch: 64
  lr: 0.001
  weight_decay: 0.0
  entropy_penalty: 0.01       # loss += eta * mean policy entropy (a penalty on wide policies)
  value_weight: 0.5           # loss += this * mean squared error to the discounted returns
  validation_share: 0.2       # share of tasks held out for validation (split by task)
  patience: 6                 # early stopping: epochs without a better validation loss
  min_improvement: 0.0001
  observation_noise: true     # train on noisy observations when execution is perturbed
  gradient_clip_norm: 5.0     # 0: no clipping
  seed: 1
