dds:
  domain_id: 17
  cell_id: bench-cell_2
  network_interface: lo
  peers: "127.0.0.1, localhost"
