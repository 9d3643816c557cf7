task:
  surrounder_gap_min: 0.05
  surrounder_gap_max: 0.03
