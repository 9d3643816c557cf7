dds:
  domain: 3
