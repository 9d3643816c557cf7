camera:
  mount:
    z_meters: 1.0
