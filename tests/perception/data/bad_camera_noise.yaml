camera:
  effects:
    noise_sigma: 80.0
