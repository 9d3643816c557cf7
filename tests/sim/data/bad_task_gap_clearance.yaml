task:
  min_clearance: 0.02
