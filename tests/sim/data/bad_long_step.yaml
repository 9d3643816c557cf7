actions:
  discrete_step: 0.05
  discrete_long_step: 0.04
