# The jaw belongs to the cell's gripper description, not to the simulation config.
world:
  gripper:
    jaw_open_gap: 0.11
