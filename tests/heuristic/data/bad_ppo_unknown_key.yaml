ppo:
  kl_weight: 1.0
