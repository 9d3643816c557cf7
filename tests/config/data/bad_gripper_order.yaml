# A closed jaw wider than the open one.
gripper:
  jaw_open_m: 0.03
  jaw_closed_m: 0.04
  jaw_speed_mps: 0.1
  finger_length_m: 0.02
  finger_width_m: 0.012
  finger_height_m: 0.06
  grip_force_n: 10.0
  push_force_n: 8.0
  push_torque_nm: 1.0
