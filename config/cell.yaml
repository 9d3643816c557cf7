# The robot cell. `can:` and `drives:` describe the CAN side (read by rhp::hal::canopen,
# cell_config.h has the schema); `arm:` (kinematics, limits, encoder scaling) belongs to the arm
# layer. Positions here are raw encoder counts.
can:
  interface: vcan0            # can0 on the robot; a missing interface falls back to loop:<name>
  bitrate: 1000000
  sync_period_us: 4000        # 250 Hz control rate
  heartbeat_producer_ms: 20
  heartbeat_timeout_ms: 50
  pdo_timeout_cycles: 3
  sdo_timeout_ms: 100
  boot_timeout_ms: 2000
  mode_switch_timeout_ms: 500 # 0x6060 written -> 0x6061 polled until it shows the mode
  # The drives supervise the master: it sends its own heartbeat (0x700 + master_node_id, state
  # operational) every master_heartbeat_ms from the control cycle, and writes each drive's
  # consumer entry 0x1016:01 = master_node_id << 16 | master_heartbeat_timeout_ms. A dead daemon
  # or a stalled control loop makes every drive perform comm_loss_reaction on its own.
  master_node_id: 127         # 1..127, not a drive's id (127 = 0x7F, heartbeat COB-ID 0x77F)
  master_heartbeat_ms: 20
  master_heartbeat_timeout_ms: 100  # >= 1.5 x master_heartbeat_ms and >= it + 2 SYNC periods
  comm_loss_reaction: quick-stop    # 0x6007: quick-stop (3) | fault (1)
  quick_stop_option_code: 6   # 0x605A: 6 = quick-stop ramp, stay in QUICK STOP ACTIVE holding
                              # position (servo on); 2 = ramp, then switch on disabled (brake)
  # EMCY policy: code class 0x00 (0x0000 error reset) is logged only; error register 0x1001
  # bits 0-5 set (generic, current, voltage, temperature, communication, profile) is an error
  # and stops the cell; bits 0-5 clear (register 0x00, or only manufacturer bit 7) is a
  # warning: logged and counted, the cell goes on.

drives:
  - name: shoulder
    node_id: 1
    sim: {min_counts: -800000, max_counts: 800000, max_velocity_cps: 600000, max_accel_cps2: 6000000, lag_s: 0.01}
  - name: elbow
    node_id: 2
    sim: {min_counts: -700000, max_counts: 700000, max_velocity_cps: 600000, max_accel_cps2: 6000000, lag_s: 0.01}
  - name: wrist
    node_id: 3
    sim: {min_counts: -600000, max_counts: 600000, max_velocity_cps: 800000, max_accel_cps2: 8000000, lag_s: 0.008}
  - name: lift
    node_id: 4
    sim: {min_counts: 0, max_counts: 400000, max_velocity_cps: 300000, max_accel_cps2: 3000000, lag_s: 0.015, initial_counts: 200000}
  - name: gripper
    node_id: 5
    sim: {min_counts: 0, max_counts: 100000, max_velocity_cps: 200000, max_accel_cps2: 2000000, lag_s: 0.02, initial_counts: 50000}

# --- gripper: the parallel-jaw gripper, one description for the simulation (planner model and
# executed world) and the arm (its gripper joint's open/closed positions). rhp::config::GripperSpec.
gripper:
  jaw_open_m: 0.08           # inner gap between the fingers when open
  jaw_closed_m: 0.0          # inner gap when closed on nothing
  jaw_speed_mps: 0.1         # rate of change of the gap (<= the gripper joint's max_vel)
  finger_length_m: 0.02      # along the approach axis
  finger_width_m: 0.012      # along the closing axis
  finger_height_m: 0.06
  grip_force_n: 10.0         # squeeze of each finger
  push_force_n: 8.0          # largest planar force of the tool
  push_torque_nm: 1.0        # largest torque about the vertical axis

# --- arm: the SCARA arm and its control loop. Units in the key names; angles rad.
arm:
  kinematics:
    link1_m: 0.55            # shoulder axis to elbow axis
    link2_m: 0.50            # elbow axis to tool centre
    base_x_m: 0.0            # shoulder axis in the cell (table) frame; table centred at the origin
    base_y_m: -0.55
    base_yaw_rad: 1.5707963  # arm zero direction points along +y of the table
    elbow: positive          # IK branch (sign of the elbow angle); fixed during a motion
    reach_min_m: 0.15        # off the folded singularity (|link1 - link2| = 0.05)
    reach_max_m: 1.02        # off the full-extension singularity (link1 + link2 = 1.05)
  workspace:                 # tool centre, cell frame: the table +-0.30 m plus the 0.08 m margin
    x_m: [-0.38, 0.38]
    y_m: [-0.38, 0.38]
  joints:
    # counts_per_unit: drive counts (0x607A/0x6064) per rad (rotary) or per m (lift, gripper).
    # Chosen so that each joint's range, speed and acceleration fit the drive emulation in
    # `drives: sim:` (counts): e.g. shoulder 2.5 rad x 320000 = 800000 counts, 1.8 rad/s = 576000 cps.
    shoulder: {min: -2.5, max: 2.5, max_vel: 1.8, max_acc: 10.0, counts_per_unit: 320000.0, offset_counts: 0, home: -1.14}
    elbow:    {min: -2.95, max: 2.95, max_vel: 2.5, max_acc: 15.0, counts_per_unit: 230000.0, offset_counts: 0, home: 2.67}
    wrist:    {min: -4.7, max: 4.7, max_vel: 6.0, max_acc: 30.0, counts_per_unit: 120000.0, offset_counts: 0, home: -3.1}
    lift:     {min: 0.0, max: 0.20, max_vel: 0.10, max_acc: 1.0, counts_per_unit: 2000000.0, offset_counts: 0, home: 0.05}
    gripper:  {min: 0.0, max: 0.10, max_vel: 0.10, max_acc: 1.0, counts_per_unit: 1000000.0, offset_counts: 0, home: 0.08}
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

# --- daemon: rhpd (rhp/app/daemon_config.h). Every key optional; these are the defaults. Its
# decisions are timed by `executive:` (ask-ahead lead, budgets) and made as `planner:` says.
daemon:
  socket: /run/rhpd/control.sock  # command interface (`rhp cell ...`, `rhp status`); the unit's RuntimeDirectory
  log_level: info            # debug | info | warn | error
  safe_stop_timeout_s: 10    # SIGTERM: the running motion may end within this, then the drives are disabled
  loop_stall_ms: 500         # no new control cycle for this long: quick stop, watchdog withheld, exit 4
  scene_source: simulated    # simulated: a virtual cell inside rhpd; virtual-cell: `rhp virtual-cell`'s scene service
  virtual_cell_socket: /run/rhpd/virtual-cell.sock  # scene service of `rhp virtual-cell` (scene_source virtual-cell)
  observation: camera        # camera: objects from marker perception on camera frames; ground-truth: the cell's own observer
  camera_source: virtual     # virtual: rendered in rhpd (scene_source simulated); socket: `rhp virtual-cell --camera-socket`; v4l2
  camera_socket: /run/rhpd/camera.sock  # camera_source socket
  camera_device: /dev/video0 # camera_source v4l2
  camera_file: camera.yaml   # camera and perception (config/camera.yaml); relative: beside this file, else the shipped one
  calibration_file: ""       # `rhp calibrate`'s output; empty: calibrate at start from the empty table
  task_seed: 1               # simulated cell: task k of a run is the generator's (task_seed, k)
  allow_fault_injection: false  # `inject` requests (held planner, stalled loop): tests of the runtime only
  home_speed_fraction: 0.5   # homing before the first task, share of the joint limits
  record: true               # record each run as a session (docs/session-format.md; `rhp session check DIR`)
  sessions_dir: /var/lib/rhpd/sessions  # one <UTC start>-<pid> directory per run; the unit's StateDirectory
  dds: true                  # publish the cell on DDS and take its commands (the dds: section below)

# --- executive: the non-real-time thread between the planner and the control thread
# (rt/executive.h; schema and ranges in rt/executive_config.h). It asks the planner for the next
# action while the current one executes, from the scene predicted at its end, checks the answer
# against the arm and hands the control thread a ready trajectory.
executive:
  lead_ms: 100               # a decision is due this long before the executing action ends
  replan_budget_ms: 300      # a decision from the actual scene (start, after a miss) is due this long after asking
  ask_ahead_budget_ms: 150   # an ask-ahead decision is due at most this long after asking (0: until lead_ms
                             # before the action ends); the planner's core is free for the rest of the action
  min_budget_ms: 20          # no decision is due sooner than this after asking
  poll_period_ms: 2
  max_candidates: 8          # ranked first actions checked against the arm, best first
  table_in_cell: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}   # table centre and axes in the arm's frame (for the scene source)

# --- planner: what decides (read by rhpd, app/daemon_config.h) and where its threads run, kept off
# the control thread's CPU (arm.rt.cpu) and bounded in number (rt/executive_config.h).
planner:
  heuristic: scripted        # scripted, default (the shipped model of action_space) or a model file
  action_space: continuous   # continuous | discrete
  rollouts: 8                # N, roll-outs per wave
  horizon: 4                 # H, actions per roll-out
  threads: 1                 # RHP workers including the planner thread
  torch_threads: 1           # intra-op threads of a learned heuristic
  cpus: [0]                  # planner, its workers, the heuristic's threads and the executive

# --- dds: the cell's topics on Cyclone DDS (rhp/hal/dds/dds_config.h): SceneState, PlannerDecision,
# ArmTelemetry, Health published by rhpd, Command taken by it. Every key optional; these are the
# defaults. Discovery is unicast to `peers` (no multicast).
dds:
  domain_id: 0               # 0..230, the DDS domain on the wire
  cell_id: cell-1            # key of every sample; a Command must name this cell
  network_interface: lo      # interface name or address; lo keeps the topics on this host
  peers: "127.0.0.1"         # comma-separated unicast discovery peers
  # security:                # DDS Security (all six files; relative to this file's directory),
  #   identity_ca: dds/identity_ca.pem           # e.g. as tools/dds_security.sh creates them
  #   identity_certificate: dds/daemon_cert.pem
  #   private_key: dds/daemon_key.pem
  #   permissions_ca: dds/permissions_ca.pem
  #   governance: dds/governance.p7s
  #   permissions: dds/daemon_permissions.p7s
