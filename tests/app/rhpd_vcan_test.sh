#!/usr/bin/env bash
# rhpd on a real SocketCAN interface (vcan0), run inside the VM of tools/vcan_vm.sh: the same
# daemon, `rhp virtual-cell` as the cell, the bus the kernel's. The checks of the loopback e2e
# test (rhpd_test.sh) that depend on the bus:
#  - the master configures and enables the drives over vcan0; a task acts through the whole stack;
#  - SIGTERM: safe stop, exit 0, every drive disabled;
#  - a drive fault (EMCY) mid-task: every drive quick-stops, the task ends naming the fault, the
#    next task recovers through a fault reset;
#  - SIGKILL with the arm enabled: every drive stops on its own (lost master heartbeat).
# The emulated VM is slow and stalls at times: the SYNC period is 20 ms (50 Hz), the supervision
# windows wide, memory not locked (mlockall of a process that maps libtorch takes the guest's
# memory); timing is not judged here.
#   rhpd_vcan_test.sh <rhpd binary> <rhp binary> <cell.yaml> <scratch dir>
set -u
rhpd=$1
rhp=$2
shipped_cell=$3
scratch=$4
rm -rf "$scratch"
mkdir -p "$scratch"
[[ -e /sys/class/net/vcan0 ]] || { echo "FAIL: no vcan0 here (run inside tools/vcan_vm.sh)"; exit 1; }
cell="$scratch/cell.yaml"
sed -e 's/sync_period_us: [0-9]*/sync_period_us: 20000/' \
    -e 's/^  heartbeat_producer_ms: [0-9]*/  heartbeat_producer_ms: 100/' \
    -e 's/^  heartbeat_timeout_ms: [0-9]*/  heartbeat_timeout_ms: 1000/' \
    -e 's/pdo_timeout_cycles: [0-9]*/pdo_timeout_cycles: 25/' \
    -e 's/sdo_timeout_ms: [0-9]*/sdo_timeout_ms: 2000/' \
    -e 's/boot_timeout_ms: [0-9]*/boot_timeout_ms: 20000/' \
    -e 's/mode_switch_timeout_ms: [0-9]*/mode_switch_timeout_ms: 5000/' \
    -e 's/master_heartbeat_ms: [0-9]*/master_heartbeat_ms: 100/' \
    -e 's/master_heartbeat_timeout_ms: [0-9]*/master_heartbeat_timeout_ms: 1500/' \
    -e 's/rate_hz: [0-9]*/rate_hz: 50/' \
    -e 's/lock_memory: true/lock_memory: false/' \
    -e 's/loop_stall_ms: [0-9]*/loop_stall_ms: 5000/' \
    -e 's/replan_budget_ms: [0-9]*/replan_budget_ms: 300/' \
    -e 's/allow_fault_injection: false/allow_fault_injection: true/' \
    -e "s|^  sessions_dir: .*|  sessions_dir: $scratch/sessions|" \
    -e 's/^  dds: true/  dds: false/' \
    -e 's/^  observation: camera/  observation: ground-truth/' "$shipped_cell" >"$cell"
# This test is about the bus: the objects come from the cell's own observer, not from rendering
# and perceiving camera frames in an emulated guest (the host's e2e tests cover the camera).
grep -q "sync_period_us: 20000" "$cell" && grep -q "lock_memory: false" "$cell" &&
  grep -q "allow_fault_injection: true" "$cell" && grep -q "observation: ground-truth" "$cell" ||
  { echo "FAIL: could not derive the test cell"; exit 1; }
control="rhpd-vcan-$$"
sock="$scratch/control.sock"
cell_sock="$scratch/virtual-cell.sock"
# shellcheck source=e2e_lib.sh
source "$(dirname "$0")/e2e_lib.sh"
# Clients in Python, not `rhp status` / `rhp cell`: in the emulated guest every start of the
# rhp binary (which maps libtorch) takes many seconds.
request() {  # <json request> ; prints the reply line
  timeout 30 python3 - "$sock" "$1" <<'PY' 2>/dev/null
import socket, sys
s = socket.socket(socket.AF_UNIX); s.settimeout(25); s.connect(sys.argv[1])
s.sendall((sys.argv[2] + "\n").encode())
print(s.makefile().readline().strip())
PY
}
status_json() { request '{"command": "status"}'; }

"$rhp" virtual-cell --iface vcan0 --config "$cell" --control "$control" --scene-socket "$cell_sock" \
  --task-seed 2 >"$scratch/virtual_cell.log" 2>&1 &
cell_pid=$!
daemon_pid=
cleanup() {
  [[ -n "$daemon_pid" ]] && kill -9 "$daemon_pid" 2>/dev/null
  kill "$cell_pid" 2>/dev/null
  wait 2>/dev/null
}
trap cleanup EXIT
for _ in $(seq 1 1200); do [[ -S "$cell_sock" ]] && break; sleep 0.1; done
[[ -S "$cell_sock" ]] || { echo "FAIL: rhp virtual-cell did not come up"; cat "$scratch/virtual_cell.log"; exit 1; }
start_daemon() {  # <log file>
  "$rhpd" --config "$cell" --iface vcan0 --socket "$sock" --rt-policy warn --scene-source virtual-cell \
    --virtual-cell-socket "$cell_sock" >"$1" 2>&1 &
  daemon_pid=$!
}
arm_command() {  # <command> ; the virtual cell's drive control channel (fault injection, status)
  timeout 30 python3 - "$control" "$1" <<'PY' 2>&1
import os, socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM); s.settimeout(25)
s.bind("\0rhpd-vcan-client-%d" % os.getpid())
s.sendto(sys.argv[2].encode(), "\0rhp-virtual-arm:" + sys.argv[1])
print(s.recv(65536).decode())
PY
}
arm_status() { arm_command status; }

start_daemon "$scratch/rhpd.log"
wait_for 180 "j['state'] == 'idle'" || fail "rhpd not ready on vcan0 within 180 s: $last"
echo "ready after $(field "$last" "j['ready_ms']") ms on vcan0"
[[ $(field "$last" "j['arm']['master']") == "operational" ]] || fail "master not operational: $last"
reply=$(request '{"command": "start"}')
[[ $(field "$reply" "j['ok']") == "True" ]] || fail "start refused: $reply"
wait_for 240 "j['tasks']['current'] is not None and j['tasks']['current']['actions'] >= 1 or j['tasks']['last'] is not None" ||
  fail "no action on vcan0 within 240 s: $last"
echo "task 0 on vcan0: $(field "$last" "(j['tasks']['current'] or j['tasks']['last'])['actions']") actions," \
  "$(field "$last" "j['planner']['decisions']") decisions"
kill -TERM "$daemon_pid"
expect_exit 60 0 "SIGTERM"
arm_status >"$scratch/arm_after_term.txt"
all_drives "$scratch/arm_after_term.txt" "402 switch on disabled" ||
  fail "after SIGTERM every drive must be disabled: $(cat "$scratch/arm_after_term.txt")"

start_daemon "$scratch/rhpd_killed.log"
wait_for 180 "j['state'] == 'idle'" || fail "second rhpd not ready: $last"
# A drive fault over vcan0 mid-task: every drive quick-stops, the task ends naming the fault.
# "Mid-task" must be certain, and a status poll in the slow guest takes seconds, long enough
# for a short task to end between the poll and the fault. So the planner is held first: the
# task starts (drives enabled, tool to the start pose, objects laid out) and then waits for its
# first decision, which cannot come before the fault does.
hold_planner() {  # <ms>
  local reply
  reply=$(request "{\"command\": \"inject\", \"fault\": \"hold-planner\", \"ms\": $1}")
  [[ $(field "$reply" "j['ok']") == "True" ]] || fail "inject hold-planner $1 refused: $reply"
}
hold_planner 600000  # released below; long, for a guest that is slow under load
reply=$(request '{"command": "start"}')
[[ $(field "$reply" "j['ok']") == "True" ]] || fail "start refused (second daemon): $reply"
wait_for 240 "j['tasks']['current'] is not None and j['arm']['all_enabled']" ||
  fail "the second task did not start: $last"
sleep 5  # the tool on its way to the start pose, or waiting for the held planner
last=$(status_json)
[[ $(field "$last" "j['tasks']['current'] is not None and j['tasks']['current']['actions'] == 0") == "True" ]] ||
  fail "with the planner held the task must be running without an action: $last"
faulted_started=$(field "$last" "j['tasks']['started']")
arm_command "emcy 3 0x2310" | grep -q "^ok" || fail "could not inject the drive fault"
wait_for 120 "j['tasks']['current'] is None and j['tasks']['started'] == $faulted_started" ||
  fail "the faulted task did not end: $last"
hold_planner 0
reason=$(field "$last" "j['tasks']['last']['outcome']")
[[ "$reason" == aborted*fault* ]] || fail "the faulted task must end 'aborted ... fault ...', not '$reason'"
arm_status | grep -q "402 operation enabled" && fail "a drive stayed enabled after the fault"
# The next task recovers through a fault reset; then SIGKILL with the arm enabled.
reply=$(request '{"command": "start"}')
[[ $(field "$reply" "j['ok']") == "True" ]] || fail "start refused after the fault: $reply"
wait_for 180 "j['arm']['all_enabled'] and j['tasks']['started'] == $((faulted_started + 1))" ||
  fail "arm not enabled again: $last"
kill -9 "$daemon_pid"
wait "$daemon_pid" 2>/dev/null
daemon_pid=
sleep 4  # master_heartbeat_timeout_ms 1500 plus the guest's slowness
arm_status >"$scratch/arm_after_kill.txt"
all_drives "$scratch/arm_after_kill.txt" "master heartbeat lost" ||
  fail "after SIGKILL every drive must have lost the master: $(cat "$scratch/arm_after_kill.txt")"
grep -q "402 operation enabled" "$scratch/arm_after_kill.txt" &&
  fail "a drive stayed enabled after the daemon died: $(cat "$scratch/arm_after_kill.txt")"

if ((failures > 0)); then
  echo "rhpd on vcan0: $failures failure(s)"
  for f in "$scratch"/*.log; do echo "--- $f"; tail -20 "$f"; done
  exit 1
fi
echo "rhpd on vcan0: all checks passed"
