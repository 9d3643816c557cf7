world:
  gripper:
    jaw_open_gap: wide
