task:
  min_clutter: 3
  max_clutter: 1
