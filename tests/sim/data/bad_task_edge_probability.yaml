task:
  profile: hard
  edge_region_probability: 1.5
