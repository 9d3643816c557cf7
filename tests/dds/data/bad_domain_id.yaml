dds:
  domain_id: 231
