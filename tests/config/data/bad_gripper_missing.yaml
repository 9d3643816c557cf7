gripper:
  jaw_open_m: 0.08
  jaw_closed_m: 0.0
