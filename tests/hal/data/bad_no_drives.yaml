can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 4000
