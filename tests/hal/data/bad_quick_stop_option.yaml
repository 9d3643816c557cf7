# 0x605A: only the quick-stop-ramp codes 2 and 6.
can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 4000
  quick_stop_option_code: 5
drives:
  - {name: shoulder, node_id: 1}
