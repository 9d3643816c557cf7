world:
  step_s: [0.01
