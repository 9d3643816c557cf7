task:
  min_clutter: 1
  profile: medium
