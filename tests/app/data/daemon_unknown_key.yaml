daemon:
  socket: /tmp/rhpd-test.sock
  loop_stal_ms: 200
