can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 4000
drives:
  - {name: shoulder, node_id: 1, sim: {mode_switch_ms: 9000}}
