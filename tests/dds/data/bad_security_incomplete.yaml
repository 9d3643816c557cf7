dds:
  security:
    identity_ca: good_dds.yaml   # exists; the other five keys are missing
