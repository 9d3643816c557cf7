camera:
  effects:
    light_min: 1.2
    light_max: 0.9
