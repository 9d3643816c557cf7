perception:
  max_speed_mps: 40.0
