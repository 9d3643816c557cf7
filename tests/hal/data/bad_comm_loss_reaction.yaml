# 0x6007: "none" would leave an enabled drive holding its last target after the master died.
can:
  interface: vcan0
  bitrate: 1000000
  sync_period_us: 4000
  comm_loss_reaction: none
drives:
  - {name: shoulder, node_id: 1}
