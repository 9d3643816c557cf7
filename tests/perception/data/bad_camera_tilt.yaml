camera:
  mount:
    pitch_rad: 0.9
