# vcan tests inside the software-emulated VM: protocol behaviour only, timing is meaningless
# there, so the rate is low and the timeouts wide: the emulated guest stalls for 100-200 ms at
# times on a loaded host, which must not read as a lost drive.
can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 20000
  heartbeat_producer_ms: 100
  heartbeat_timeout_ms: 500
  pdo_timeout_cycles: 12
  sdo_timeout_ms: 1000
  boot_timeout_ms: 10000
  mode_switch_timeout_ms: 3000
  master_node_id: 127
  master_heartbeat_ms: 100
  master_heartbeat_timeout_ms: 1500
  comm_loss_reaction: quick-stop
  quick_stop_option_code: 6
drives:
  - {name: shoulder, node_id: 1, sim: {min_counts: -800000, max_counts: 800000, max_velocity_cps: 600000, max_accel_cps2: 6000000, lag_s: 0.01, initial_counts: 120000}}
  - {name: elbow, node_id: 2, sim: {min_counts: -700000, max_counts: 700000, max_velocity_cps: 600000, max_accel_cps2: 6000000, lag_s: 0.01, initial_counts: -90000}}
  - {name: wrist, node_id: 3, sim: {min_counts: -600000, max_counts: 600000, max_velocity_cps: 800000, max_accel_cps2: 8000000, lag_s: 0.008, initial_counts: 60000}}
  - {name: lift, node_id: 4, sim: {min_counts: 0, max_counts: 400000, max_velocity_cps: 300000, max_accel_cps2: 3000000, lag_s: 0.015, initial_counts: 200000}}
  - {name: gripper, node_id: 5, sim: {min_counts: 0, max_counts: 100000, max_velocity_cps: 200000, max_accel_cps2: 2000000, lag_s: 0.02, initial_counts: 50000}}
