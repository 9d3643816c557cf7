camera:
  table_markers:
    dictionary: 7x7_1000
