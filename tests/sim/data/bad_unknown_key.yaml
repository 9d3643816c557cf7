reward:
  discont: 0.9
