reward:
  max_actions: 20
actions:
  discrete_step: 0.04
