# The master's own node id must not be a drive's.
can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 4000
  master_node_id: 2
drives:
  - {name: shoulder, node_id: 1}
  - {name: elbow, node_id: 2}
