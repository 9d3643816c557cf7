task:
  profile: hard
  push_only_probability: 0.5
  min_clutter: 4
