can:
  interface: vcan0
  bitrate: 500000
  sync_period_us: 4000
  heartbeat_producer_ms: 20
  heartbeat_timeout_ms: 25
drives:
  - {name: shoulder, node_id: 1}
