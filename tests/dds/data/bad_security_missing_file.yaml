dds:
  security:
    identity_ca: no_such_identity_ca.pem
    identity_certificate: no_such_cert.pem
    private_key: no_such_key.pem
    permissions_ca: no_such_permissions_ca.pem
    governance: no_such_governance.p7s
    permissions: no_such_permissions.p7s
