# Helpers of the rhpd end-to-end scripts (sourced). The caller defines status_json (prints the
# daemon's status reply) and uses $daemon_pid for the daemon under test.
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
field() {  # <json> <python expression on j>
  python3 -c "import json,sys; j=json.loads(sys.argv[1]); print($2)" "$1" 2>/dev/null
}
wait_for() {  # <seconds> <python condition on j> ; leaves the last status in $last
  local deadline=$((SECONDS + $1))
  while ((SECONDS < deadline)); do
    last=$(status_json)
    if [[ -n "$last" && $(field "$last" "bool($2)") == "True" ]]; then return 0; fi
    sleep 0.2
  done
  return 1
}
# Waits up to <seconds> for $daemon_pid to exit and checks its exit code; leaves it in $code and
# clears $daemon_pid.
expect_exit() {  # <seconds> <expected code> <what happened>
  local tenths=$(($1 * 10))
  for _ in $(seq 1 "$tenths"); do kill -0 "$daemon_pid" 2>/dev/null || break; sleep 0.1; done
  if kill -0 "$daemon_pid" 2>/dev/null; then
    fail "rhpd still running $1 s after $3"
    code=-1
  else
    wait "$daemon_pid"
    code=$?
    [[ $code -eq $2 ]] || fail "rhpd exited $code after $3, expected $2"
  fi
  daemon_pid=
}
# Every one of the five drives shows <text> in the drives' status report <file>.
all_drives() {  # <file> <text>
  [[ $(grep -c "$2" "$1") == 5 ]]
}
