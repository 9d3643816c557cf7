planer:
  budget_ms: 50
