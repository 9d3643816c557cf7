# Training of the learned heuristic: the embedded defaults, spelled out (heuristic/training_config.h
# and heuristic/rrt.h document every key). `rhp collect`, `rhp train il` and `rhp train ppo` read
# this file with --training-config; every value is range-checked at load and unknown keys are
# refused.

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
  failed_value_weight: 1.0    # a failed teacher episode's step in that error, against a solved one's (0: left out)
  validation_share: 0.2       # share of tasks held out for validation (split by task)
  patience: 6                 # early stopping: epochs without a better validation loss
  min_improvement: 0.0001
  observation_noise: true     # train on noisy observations when execution is perturbed
  gradient_clip_norm: 5.0     # 0: no clipping
  seed: 1

# Reinforcement learning from the imitation model (`rhp train ppo`): actor-critic with PPO's
# clipped surrogate and the baseline update. Rewards and the discount are the simulation config's
# (reward: +1 success, -1 drop, -0.01 per action, gamma 0.95).
ppo:
  iterations: 40
  episodes_per_iteration: 32  # roll-out episodes per iteration, each on a fresh training task
  epochs: 4                   # passes of the PPO optimisation over the batch
  batch: 64                   # transitions per optimiser step
  lr: 0.0001                  # Adam learning rate
  clip_epsilon: 0.2           # epsilon of the clipped surrogate
  value_weight: 0.5           # beta: loss += beta * mean squared one-step value error
  entropy_bonus: 0.001        # delta: loss -= delta * mean entropy (a bonus)
  advantage: one_step         # one_step (the paper's) or gae
  gae_lambda: 0.95            # with advantage: gae
  normalise_advantages: true  # standardise each batch's advantages
  baseline_update: true       # the baseline update before each optimisation (false: ablation)
  baseline_epochs: 2          # passes of the baseline update over the batch
  baseline_kl_weight: 1.0     # zeta: weight of KL(pi_old || pi_theta) in the baseline update
  gradient_clip_norm: 1.0     # 0: no clipping
  eval_every: 1               # held-out evaluation of the policy alone every this many iterations
  eval_tasks: 20              # held-out tasks per evaluation
  eval_greedy: true           # evaluate the policy's mode (false: samples)
  task_seed: 1001             # training tasks
  eval_task_seed: 7777        # held-out tasks (never trained on; must differ from task_seed)
  seed: 1                     # policy samples, execution perturbations, shuffles
  threads: 0                  # roll-out threads, 0: one per core
