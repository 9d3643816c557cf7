world:
  gripper:
    finger_clearance: wide
