ppo:
  clip_epsilon: 1.5
