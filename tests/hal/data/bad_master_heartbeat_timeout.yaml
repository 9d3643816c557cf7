# The drives' timeout on the master's heartbeat must leave room for one late control cycle.
can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 10000
  master_heartbeat_ms: 20
  master_heartbeat_timeout_ms: 35
drives:
  - {name: shoulder, node_id: 1}
