task:
  profile: sparse
  max_clutter: 3
