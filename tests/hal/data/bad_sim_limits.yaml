can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 4000
drives:
  - {name: lift, node_id: 4, sim: {min_counts: 1000, max_counts: 10}}
