# bad fixture: reach_min inside |link1-link2|
# --- arm: the SCARA arm and its control loop. Units in the key names; angles rad.
arm:
  kinematics:
    link1_m: 0.55            # shoulder axis to elbow axis
    link2_m: 0.50            # elbow axis to tool centre
    base_x_m: 0.0            # shoulder axis in the cell (table) frame; table centred at the origin
    base_y_m: -0.55
    base_yaw_rad: 1.5707963  # arm zero direction points along +y of the table
    elbow: positive          # IK branch (sign of the elbow angle); fixed during a motion
    reach_min_m: 0.01        # off the folded singularity (|link1 - link2| = 0.05)
    reach_max_m: 1.02        # off the full-extension singularity (link1 + link2 = 1.05)
  workspace:                 # tool centre, cell frame: the table +-0.30 m plus the 0.08 m margin
    x_m: [-0.38, 0.38]
    y_m: [-0.38, 0.38]
  joints:
    # counts_per_unit: encoder counts per rad (rotary) or per m (lift, gripper), gear included.
    shoulder: {min: -2.5, max: 2.5, max_vel: 2.0, max_acc: 10.0, counts_per_unit: 2086076.6, offset_counts: 0, home: -1.14}
    elbow:    {min: -2.95, max: 2.95, max_vel: 3.0, max_acc: 15.0, counts_per_unit: 1668861.3, offset_counts: 0, home: 2.67}
    wrist:    {min: -4.7, max: 4.7, max_vel: 6.0, max_acc: 30.0, counts_per_unit: 1043038.3, offset_counts: 0, home: -3.1}
    lift:     {min: 0.0, max: 0.20, max_vel: 0.10, max_acc: 1.0, counts_per_unit: 13107200.0, offset_counts: 0, home: 0.05}
    gripper:  {min: 0.0, max: 0.10, max_vel: 0.10, max_acc: 1.0, counts_per_unit: 2048000.0, offset_counts: 0, home: 0.08}
  motion:
    max_speed_mps: 0.15        # tool centre along a straight-line action
    max_accel_mps2: 0.5
    max_yaw_rate_radps: 1.0
    max_yaw_accel_radps2: 4.0
    max_time_scale: 4.0        # largest slow-down to meet joint vel/acc limits before refusing
    work_height_m: 0.05        # lift position for planar table work
  control:
    rate_hz: 250               # 1..1000; refused if the CAN cycle traffic exceeds bus_load_limit
    bus_load_limit: 0.6
  rt:
    policy: warn               # enforce on the robot; warn = report and continue (CI, dev hosts)
    lock_memory: true
    fifo_priority: 80
    cpu: 1
    prefault_stack_kib: 256

gripper:
  jaw_open_m: 0.08
  jaw_closed_m: 0.0
  jaw_speed_mps: 0.1
  finger_length_m: 0.02
  finger_width_m: 0.012
  finger_height_m: 0.06
  grip_force_n: 10.0
  push_force_n: 8.0
  push_torque_nm: 1.0
