# Host integration tests (loopback bus): 250 Hz, tolerant enough of a loaded 2-core CI machine.
# Every drive starts away from 0 counts, so that a target of 0 in a first RPDO would show.
can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 4000
  heartbeat_producer_ms: 20
  heartbeat_timeout_ms: 100
  pdo_timeout_cycles: 8
  sdo_timeout_ms: 200
  boot_timeout_ms: 3000
  mode_switch_timeout_ms: 500
  master_node_id: 127
  master_heartbeat_ms: 20
  master_heartbeat_timeout_ms: 100
  comm_loss_reaction: quick-stop
  quick_stop_option_code: 6
drives:
  - {name: shoulder, node_id: 1, sim: {min_counts: -800000, max_counts: 800000, max_velocity_cps: 600000, max_accel_cps2: 6000000, lag_s: 0.01, initial_counts: 120000}}
  - {name: elbow, node_id: 2, sim: {min_counts: -700000, max_counts: 700000, max_velocity_cps: 600000, max_accel_cps2: 6000000, lag_s: 0.01, initial_counts: -90000}}
  - {name: wrist, node_id: 3, sim: {min_counts: -600000, max_counts: 600000, max_velocity_cps: 800000, max_accel_cps2: 8000000, lag_s: 0.008, initial_counts: 60000}}
  - {name: lift, node_id: 4, sim: {min_counts: 0, max_counts: 400000, max_velocity_cps: 300000, max_accel_cps2: 3000000, lag_s: 0.015, initial_counts: 200000}}
  - {name: gripper, node_id: 5, sim: {min_counts: 0, max_counts: 100000, max_velocity_cps: 200000, max_accel_cps2: 2000000, lag_s: 0.02, initial_counts: 50000}}
arm:
  # Owned by the arm layer; the CAN reader must ignore it.
  anything: [1, 2, 3]
