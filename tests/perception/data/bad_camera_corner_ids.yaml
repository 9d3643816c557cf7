camera:
  table_markers:
    corner_ids: [1, 2, 2, 3]
