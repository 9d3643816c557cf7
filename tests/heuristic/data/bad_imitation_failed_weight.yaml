imitation:
  epochs: 5
  failed_value_weight: 150
