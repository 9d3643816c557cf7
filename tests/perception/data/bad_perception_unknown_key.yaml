perception:
  min_confidance: 0.5
