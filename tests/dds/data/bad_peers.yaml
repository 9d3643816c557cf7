dds:
  peers: "127.0.0.1,,localhost"
