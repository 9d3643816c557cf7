#!/usr/bin/env bash
# End-to-end test of rhpd on a loopback bus against `rhp virtual-arm`, driven as an operator
# would through `rhp cell` and `rhp status`:
#  - ready (status answers, drives configured) and refusals of bad commands;
#  - one task through the whole stack (scene, planner, arm over CAN) to a real outcome;
#  - pause holds the task, resume continues it, stop ends it;
#  - a drive fault mid-task quick-stops every drive, ends the task with the reason, and the next
#    task recovers (fault reset);
#  - a held planner (fault injection): the arm holds at the action boundary, the miss is
#    counted on the control side, the executive re-plans from the observed scene and the task
#    goes on;
#  - SIGTERM: safe stop (drives disabled) and exit 0;
#  - the objects seen through the camera: the in-process virtual camera by default, and the frames
#    a separate `rhp virtual-cell` process renders and serves (its world follows the drives): a
#    task to an outcome;
#  - a stalled control loop (fault injection) under the notify protocol: quick stop, no more
#    watchdog keep-alives, exit 4; the drives stop;
#  - SIGKILL of a daemon whose arm is enabled: the drives quick-stop on their own (lost master
#    heartbeat).
#   rhpd_test.sh <rhpd binary> <rhp binary> <cell.yaml> <scratch dir>
set -u
rhpd=$1
rhp=$2
shipped_cell=$3
scratch=$4
rm -rf "$scratch"
mkdir -p "$scratch"
# The virtual arm is an ordinary process on a shared, possibly sanitizer-slowed machine: widen the
# supervision windows of both sides (the robot's stay as shipped): the master's of the drives and
# the drives' of the master (a starved daemon must not look dead). A small first-decision budget
# keeps the task short.
cell="$scratch/cell.yaml"
dds_domain=171  # this test's DDS domain (the dds tests use others)
sed -e 's/pdo_timeout_cycles: [0-9]*/pdo_timeout_cycles: 25/' \
    -e 's/^  heartbeat_timeout_ms: [0-9]*/  heartbeat_timeout_ms: 250/' \
    -e 's/master_heartbeat_timeout_ms: [0-9]*/master_heartbeat_timeout_ms: 500/' \
    -e 's/replan_budget_ms: [0-9]*/replan_budget_ms: 60/' \
    -e 's/allow_fault_injection: false/allow_fault_injection: true/' \
    -e "s|^  sessions_dir: .*|  sessions_dir: $scratch/sessions|" \
    -e "s/^  domain_id: [0-9]*/  domain_id: $dds_domain/" "$shipped_cell" >"$cell"
grep -q "pdo_timeout_cycles: 25" "$cell" && grep -q "allow_fault_injection: true" "$cell" &&
  grep -q "sessions_dir: $scratch/sessions" "$cell" ||
  { echo "FAIL: could not derive the test cell"; exit 1; }
bus="loop:rhpd-$$"
control="rhpd-test-$$"
sock="$scratch/control.sock"
# shellcheck source=e2e_lib.sh
source "$(dirname "$0")/e2e_lib.sh"

"$rhp" virtual-arm --iface "$bus" --config "$cell" --control "$control" --seconds 600 --fifo-priority 70 \
  >"$scratch/virtual_arm.log" 2>&1 &
arm_pid=$!
daemon_pid=
cleanup() {
  [[ -n "$daemon_pid" ]] && kill -9 "$daemon_pid" 2>/dev/null
  kill "$arm_pid" 2>/dev/null
  wait 2>/dev/null
}
trap cleanup EXIT
sleep 0.5

status_json() { timeout 10 "$rhp" status --socket "$sock" --json 2>/dev/null; }
# A stand-in for systemd's notify socket: binds <socket>, writes "<monotonic s> <message>" lines
# to <file> until nothing came for <idle s> (or STOPPING=1 arrived, unless <all> is "all").
notify_listener() {  # <socket> <file> <idle s> [all]
  python3 - "$1" "$2" "$3" "${4:-}" <<'PY'
import socket, sys, time
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(sys.argv[1])
s.settimeout(float(sys.argv[3]))
with open(sys.argv[2], "w") as out:
    try:
        while True:
            msg = s.recv(4096).decode()
            out.write("%.3f %s\n" % (time.monotonic(), msg.replace("\n", " | ")))
            out.flush()
            if "STOPPING=1" in msg and sys.argv[4] != "all":
                break
    except socket.timeout:
        pass
PY
}
# Fault injection through the command socket (the test cell allows it); prints the reply.
inject() {  # <fault> <ms>
  python3 - "$sock" "$1" "$2" <<'PY'
import json, socket, sys
s = socket.socket(socket.AF_UNIX); s.connect(sys.argv[1])
s.sendall((json.dumps({"command": "inject", "fault": sys.argv[2], "ms": float(sys.argv[3])}) + "\n").encode())
print(s.makefile().readline().strip())
PY
}
start_daemon() {  # <log file>
  "$rhpd" --config "$cell" --iface "$bus" --socket "$sock" --rt-policy warn >"$1" 2>&1 &
  daemon_pid=$!
}

# --- start-up and refusals
# An override out of its range is refused before anything starts, naming it and its bounds.
"$rhpd" --config "$cell" --iface "$bus" --socket "$sock" --ask-ahead-budget-ms 5 \
  >"$scratch/bad_override.log" 2>&1
rc=$?
[[ $rc -eq 2 ]] || fail "--ask-ahead-budget-ms 5 exited $rc, not 2: $(cat "$scratch/bad_override.log")"
grep -q -- "--ask-ahead-budget-ms 5.*min_budget_ms" "$scratch/bad_override.log" ||
  fail "the refusal does not name the option and its bound: $(cat "$scratch/bad_override.log")"
t0=$(date +%s.%N)
start_daemon "$scratch/rhpd.log"
wait_for 30 "j['state'] == 'idle'" || fail "rhpd not ready within 30 s: $last"
t1=$(date +%s.%N)
echo "ready after $(field "$last" "j['ready_ms']") ms (daemon), $(python3 -c "print(round($t1 - $t0, 2))") s wall;" \
  "resident $(field "$last" "j['process']['rss_kib']") KiB"
[[ $(field "$last" "j['arm']['master']") == "operational" ]] || fail "master not operational when ready: $last"
"$rhp" cell start --socket "$sock" --target 3 >"$scratch/bad_target.txt" 2>&1 && fail "an unknown target was accepted"
grep -q "unknown target 3" "$scratch/bad_target.txt" || fail "unknown target: $(cat "$scratch/bad_target.txt")"
"$rhp" cell start --socket "$sock" --region 0.5 0 >"$scratch/bad_region.txt" 2>&1 && fail "a region off the table was accepted"
grep -q "off the table" "$scratch/bad_region.txt" || fail "off-table region: $(cat "$scratch/bad_region.txt")"

# --- one task through the whole stack
"$rhp" cell start --socket "$sock" --target 0 >"$scratch/start.txt" 2>&1 || fail "start refused: $(cat "$scratch/start.txt")"
wait_for 240 "j['tasks']['last'] is not None and j['tasks']['current'] is None" ||
  fail "the task did not end within 240 s: $last"
outcome=$(field "$last" "j['tasks']['last']['outcome']")
actions=$(field "$last" "j['tasks']['last']['actions']")
decisions=$(field "$last" "j['planner']['decisions']")
echo "task 0: $outcome after $actions actions; $decisions decisions, $(field "$last" "j['planner']['misses']") misses," \
  "idle fraction $(field "$last" "round(j['motion']['idle_fraction'], 3)")"
case "$outcome" in success | dropped | timeout) ;; *) fail "task 0 ended '$outcome', not a task outcome" ;; esac
[[ "$actions" =~ ^[0-9]+$ && "$actions" -ge 1 ]] || fail "task 0 took no action"
[[ "$decisions" == "$actions" ]] || fail "decisions ($decisions) != actions ($actions)"
# The shipped cell sees the objects through the camera: the in-process virtual camera, perceived
# frame by frame, calibrated from the empty table at start.
[[ $(field "$last" "j['perception']['camera'] == 'virtual' and j['perception']['frames'] >= 10 and j['perception']['failure'] == '' and 0 < j['perception']['calibration_rms_px'] < 2") == "True" ]] ||
  fail "the task must have been seen through the virtual camera: $(field "$last" "j['perception']")"
[[ $(field "$last" "j['arm']['homed'] and j['arm']['all_enabled']") == "True" ]] ||
  fail "after a task the arm must be homed and enabled: $last"
"$rhp" status --socket "$sock" >"$scratch/status.txt" 2>&1 || fail "rhp status failed"
grep -q "^tasks: 1 started" "$scratch/status.txt" || fail "rhp status: $(cat "$scratch/status.txt")"

# --- pause, resume, stop
"$rhp" cell start --socket "$sock" >/dev/null 2>&1 || fail "second start refused"
wait_for 30 "j['tasks']['current'] is not None and j['tasks']['current']['actions'] >= 1" ||
  fail "task 1 did not start acting: $last"
"$rhp" cell pause --socket "$sock" >/dev/null || fail "pause refused"
wait_for 20 "j['state'] == 'paused'" || fail "not paused: $last"
held=$(field "$last" "j['tasks']['current']['actions']")
sleep 1.5
now=$(field "$(status_json)" "j['tasks']['current']['actions']")
[[ "$now" == "$held" ]] || fail "actions went on while paused ($held -> $now)"
"$rhp" cell resume --socket "$sock" >/dev/null || fail "resume refused"
wait_for 60 "j['tasks']['current'] is None or j['tasks']['current']['actions'] > $held" ||
  fail "no progress after resume: $last"
"$rhp" cell stop --socket "$sock" >/dev/null || fail "stop refused"
wait_for 60 "j['tasks']['current'] is None and j['tasks']['started'] == 2" || fail "task 1 did not stop: $last"

# --- DDS: a late joiner gets the current scene and the arm's telemetry; commands over DDS start
#     and stop a task as the control socket's do
timeout 60 "$rhp" dds echo SceneState --config "$cell" --count 1 --timeout 20 >"$scratch/dds_scene.jsonl" 2>&1 ||
  fail "rhp dds echo SceneState: $(tail -3 "$scratch/dds_scene.jsonl")"
timeout 60 "$rhp" dds echo ArmTelemetry --config "$cell" --count 1 --timeout 20 >"$scratch/dds_telemetry.jsonl" 2>&1 ||
  fail "rhp dds echo ArmTelemetry: $(tail -3 "$scratch/dds_telemetry.jsonl")"
python3 - "$scratch/dds_scene.jsonl" "$scratch/dds_telemetry.jsonl" <<'PY' || fail "DDS samples: $(head -c 1500 "$scratch/dds_scene.jsonl") $(head -c 1500 "$scratch/dds_telemetry.jsonl")"
import json, sys
def first(path):
    for line in open(path):
        line = line.strip()
        if line.startswith("{"):
            return json.loads(line)
    raise AssertionError("no JSON sample in " + path)
scene, telemetry = first(sys.argv[1]), first(sys.argv[2])
text = json.dumps(scene)
assert "objects" in text and '"cell-1"' in text, scene
assert len(json.dumps(telemetry).split('"drive_state"')) - 1 == 5, telemetry
print("dds: late joiner got the scene and telemetry of cell-1")
PY
started_before=$(field "$(status_json)" "j['tasks']['started']")
timeout 60 "$rhp" dds send start --config "$cell" --region 0.05 0.0 --radius 0.05 --issuer rhpd-e2e \
  >"$scratch/dds_start.txt" 2>&1 || fail "rhp dds send start: $(cat "$scratch/dds_start.txt")"
wait_for 30 "j['tasks']['started'] == $started_before + 1" || fail "a start over DDS did not start a task: $last"
timeout 60 "$rhp" dds send stop --config "$cell" --issuer rhpd-e2e >"$scratch/dds_stop.txt" 2>&1 ||
  fail "rhp dds send stop: $(cat "$scratch/dds_stop.txt")"
wait_for 60 "j['tasks']['current'] is None" || fail "a stop over DDS did not stop the task: $last"
grep -q "dds: start from rhpd-e2e" "$scratch/rhpd.log" || fail "the DDS command is not in the log"

# --- a held planner: the arm holds at the boundary (a control-side miss), then the task goes on
"$rhp" cell start --socket "$sock" >/dev/null 2>&1 || fail "start refused (held planner)"
wait_for 60 "j['tasks']['current'] is not None and j['tasks']['current']['actions'] >= 1" ||
  fail "task did not start acting (held planner): $last"
misses_before=$(field "$last" "j['planner']['misses']")
started_before=$(field "$last" "j['tasks']['started']")
reply=$(inject hold-planner 2500)
[[ $(field "$reply" "j['ok']") == "True" ]] || fail "inject hold-planner refused: $reply"
if wait_for 30 "j['planner']['misses'] > $misses_before or j['tasks']['current'] is None"; then
  if [[ $(field "$last" "j['tasks']['current'] is None") == "True" ]]; then
    echo "held planner: the task ended before a boundary passed; not counted"
  else
    held_at=$(field "$last" "j['tasks']['current']['actions']")
    wait_for 60 "j['tasks']['current'] is None or j['tasks']['current']['actions'] > $held_at" ||
      fail "no action after the held planner: $last"
    echo "held planner: $(field "$last" "j['planner']['misses']") misses (was $misses_before), the task went on"
  fi
else
  fail "a held planner was not counted as a miss: $last"
fi
grep -q "fault injection: planner decisions held" "$scratch/rhpd.log" || fail "the held planner is not in the log"
for bad in "hold-planner 600001 600000" "stall-loop 60001 60000"; do
  read -r fault ms limit <<<"$bad"
  reply=$(inject "$fault" "$ms")
  [[ $(field "$reply" "j['ok']") == "False" && $(field "$reply" "j['error']") == *"[0, $limit]"* ]] ||
    fail "inject $fault $ms must be refused naming [0, $limit]: $reply"
done
"$rhp" cell stop --socket "$sock" >/dev/null || fail "stop refused (held planner)"
wait_for 60 "j['tasks']['current'] is None and j['tasks']['started'] == $started_before" ||
  fail "the held-planner task did not stop: $last"

# --- a drive fault mid-task: quick stop, the task ends with the reason, the next task recovers.
#     The planner is held first, so that the task cannot end on its own before the fault
#     arrives (a short task on a loaded machine could); released once the fault is judged.
aborted_before=$(field "$(status_json)" "j['tasks']['aborted']")
faulted_task=$(($(field "$(status_json)" "j['tasks']['started']") + 1))
reply=$(inject hold-planner 600000)
[[ $(field "$reply" "j['ok']") == "True" ]] || fail "inject hold-planner refused: $reply"
"$rhp" cell start --socket "$sock" >/dev/null 2>&1 || fail "third start refused"
wait_for 60 "j['tasks']['current'] is not None and j['arm']['all_enabled']" ||
  fail "task 2 did not start: $last"
sleep 2  # the tool on its way to the start pose, or waiting for the held planner
[[ $(field "$(status_json)" "j['tasks']['current'] is not None and j['tasks']['current']['actions'] == 0") == "True" ]] ||
  fail "with the planner held the task must be running without an action: $last"
"$rhp" virtual-arm --control "$control" --send "emcy 3 0x2310" >"$scratch/emcy.txt" 2>&1 ||
  fail "could not inject the drive fault: $(cat "$scratch/emcy.txt")"
wait_for 30 "j['tasks']['current'] is None and j['tasks']['started'] == $faulted_task" ||
  fail "the faulted task did not end: $last"
reason=$(field "$last" "j['tasks']['last']['outcome']")
[[ "$reason" == aborted*fault* ]] || fail "the faulted task must end 'aborted ... fault ...', not '$reason'"
[[ $(field "$last" "j['tasks']['aborted'] == $aborted_before + 1") == "True" ]] ||
  fail "the faulted task is not counted as aborted: $last"
"$rhp" virtual-arm --control "$control" --send status >"$scratch/arm_after_fault.txt" 2>&1
grep -q "402 operation enabled" "$scratch/arm_after_fault.txt" &&
  fail "a drive stayed enabled after the fault: $(cat "$scratch/arm_after_fault.txt")"
grep -q "rhpd \[error\] .*master faulted" "$scratch/rhpd.log" || fail "the fault is not in the log"
reply=$(inject hold-planner 0)
[[ $(field "$reply" "j['ok']") == "True" ]] || fail "releasing the held planner refused: $reply"
"$rhp" cell start --socket "$sock" >/dev/null 2>&1 || fail "start after the fault refused"
wait_for 60 "j['tasks']['current'] is not None and j['tasks']['current']['actions'] >= 1" ||
  fail "no task could run after the fault (fault reset): $last"
"$rhp" cell stop --socket "$sock" >/dev/null || fail "stop refused (after the fault)"
wait_for 60 "j['tasks']['current'] is None and j['tasks']['started'] == $((faulted_task + 1))" ||
  fail "the task after the fault did not stop: $last"

# --- SIGTERM: safe stop, exit 0
kill -TERM "$daemon_pid"
expect_exit 30 0 "SIGTERM"
grep -q "safe stop: drives disabled" "$scratch/rhpd.log" || fail "no safe stop in the log"
"$rhp" virtual-arm --control "$control" --send status >"$scratch/arm_after_term.txt" 2>&1
all_drives "$scratch/arm_after_term.txt" "402 switch on disabled" ||
  fail "after SIGTERM every drive must be disabled: $(cat "$scratch/arm_after_term.txt")"
[[ -e "$sock" ]] && fail "the control socket was not removed"

# --- the run's recorded session: sound, closed cleanly, every stream fed
# <daemon log> <clean: True|False> ; checks the session the daemon named in its log
check_session() {
  local dir
  dir=$(sed -n 's/.*recording the session to \(.*\)$/\1/p' "$1" | head -1)
  [[ -n "$dir" && -f "$dir/manifest.json" ]] || { fail "no recorded session named in $1"; return; }
  "$rhp" session check "$dir" --json >"$dir.check.json" 2>"$dir.check.err" ||
    { fail "rhp session check refused $dir: $(cat "$dir.check.err") $(head -c 2000 "$dir.check.json")"; return; }
  python3 - "$dir.check.json" "$2" <<'PY' || fail "session $dir: $(cat "$dir.check.json" | head -c 3000)"
import json, sys
r = json.load(open(sys.argv[1])); clean = sys.argv[2] == "True"
s = r["streams"]
assert r["ok"] and not r["errors"], r["errors"]
assert r["closed_cleanly"] == clean, ("closed_cleanly", r["closed_cleanly"])
assert s["telemetry"]["records"] >= 50, s["telemetry"]
assert r["can_log"]["frames"] >= 100 and not r["can_log"]["error"], r["can_log"]
if clean:
    assert s["scene"]["records"] >= 1 and s["decision"]["records"] >= 1, (s["scene"], s["decision"])
    assert s["camera"]["records"] >= 10, ("the camera's frames are recorded", s["camera"])
    assert s["command"]["records"] >= 1 and s["events"]["records"] >= 2, (s["command"], s["events"])
    assert s["dds"]["records"] >= 10, ("the IDL and the samples published on DDS", s["dds"])
    assert not any(v["torn_tail"] for v in s.values()), "a cleanly closed session has no torn tail"
PY
  echo "session $(basename "$dir"): $(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(', '.join('%s %d' % (k, v['records']) for k, v in r['streams'].items()), '; can', r['can_log']['frames'], '; clean', r['closed_cleanly'])" "$dir.check.json")"
}
check_session "$scratch/rhpd.log" True

# --- under systemd's notify protocol (a stand-in notify socket): READY=1 once ready, WATCHDOG=1
#     keep-alives at half of WATCHDOG_USEC, STOPPING=1 on SIGTERM; a second SIGTERM during a
#     task quick-stops, still exit 0
notify="$scratch/notify.sock"
notify_listener "$notify" "$scratch/notify.txt" 60 &
notify_pid=$!
for _ in $(seq 1 100); do [[ -S "$notify" ]] && break; sleep 0.1; done  # the listener is bound
[[ -S "$notify" ]] || fail "the notify listener did not start"
NOTIFY_SOCKET="$notify" WATCHDOG_USEC=400000 \
  "$rhpd" --config "$cell" --iface "$bus" --socket "$sock" --rt-policy warn >"$scratch/rhpd_notify.log" 2>&1 &
daemon_pid=$!
wait_for 30 "j['state'] == 'idle'" || fail "rhpd (notify) not ready: $last"
"$rhp" cell start --socket "$sock" >/dev/null 2>&1 || fail "start refused (notify)"
wait_for 60 "j['tasks']['current'] is not None and j['tasks']['current']['actions'] >= 1" ||
  fail "task did not start acting (notify): $last"
# Both signals inside one motion: the first right after an action starts (the safe stop then
# waits for that motion to end), the second once the first was taken (signals of one kind
# that are pending together merge into one).
n=$(field "$last" "j['tasks']['current']['actions']")
wait_for 30 "j['tasks']['current'] is not None and j['tasks']['current']['actions'] > $n" ||
  fail "no further action (notify): $last"
kill -TERM "$daemon_pid"
for _ in $(seq 1 250); do grep -q "signal Terminated" "$scratch/rhpd_notify.log" && break; sleep 0.02; done
kill -TERM "$daemon_pid"
for _ in $(seq 1 300); do kill -0 "$daemon_pid" 2>/dev/null || break; sleep 0.1; done
wait "$daemon_pid"
code=$?
daemon_pid=
wait "$notify_pid" 2>/dev/null
[[ $code -eq 0 ]] || fail "rhpd exited $code after two SIGTERMs, expected 0"
grep -q "second signal: quick stop" "$scratch/rhpd_notify.log" || fail "no quick stop after the second SIGTERM"
grep -q "READY=1" "$scratch/notify.txt" || fail "no READY=1: $(cat "$scratch/notify.txt")"
grep -q "STOPPING=1" "$scratch/notify.txt" || fail "no STOPPING=1"
keep_alives=$(grep -c "WATCHDOG=1" "$scratch/notify.txt")
((keep_alives >= 3)) || fail "only $keep_alives watchdog keep-alives"
# At half of 0.4 s: no gap between keep-alives may come near the timeout.
gap=$(grep "WATCHDOG=1" "$scratch/notify.txt" | awk 'NR > 1 { d = $1 - p; if (d > m) m = d } { p = $1 } END { print m + 0 }')
python3 -c "import sys; sys.exit(0 if $gap < 0.4 else 1)" || fail "a watchdog keep-alive gap of $gap s (timeout 0.4 s)"
echo "notify: $keep_alives keep-alives, largest gap $gap s"
"$rhp" virtual-arm --control "$control" --send status >"$scratch/arm_after_quick.txt" 2>&1
grep -q "402 operation enabled" "$scratch/arm_after_quick.txt" &&
  fail "a drive stayed enabled after the quick stop: $(cat "$scratch/arm_after_quick.txt")"

# --- SIGKILL with the arm enabled: the drives stop on their own
start_daemon "$scratch/rhpd_killed.log"
wait_for 30 "j['state'] == 'idle'" || fail "second rhpd not ready: $last"
"$rhp" cell start --socket "$sock" >/dev/null 2>&1 || fail "start refused (second daemon)"
wait_for 60 "j['arm']['all_enabled'] and j['tasks']['current'] is not None" || fail "arm not enabled: $last"
kill -9 "$daemon_pid"
wait "$daemon_pid" 2>/dev/null
daemon_pid=
sleep 1
"$rhp" virtual-arm --control "$control" --send status >"$scratch/arm_after_kill.txt" 2>&1
all_drives "$scratch/arm_after_kill.txt" "master heartbeat lost" ||
  fail "after SIGKILL every drive must have lost the master: $(cat "$scratch/arm_after_kill.txt")"
grep -q "402 operation enabled" "$scratch/arm_after_kill.txt" &&
  fail "a drive stayed enabled after the daemon died: $(cat "$scratch/arm_after_kill.txt")"
# The killed daemon's session: sound up to what it wrote last (at most a torn tail per stream).
check_session "$scratch/rhpd_killed.log" False

# --- scenes from `rhp virtual-cell` (its own bus: the drives there, the world following them)
kill "$arm_pid" 2>/dev/null
wait "$arm_pid" 2>/dev/null
cell_bus="loop:rhpd-cell-$$"
cell_sock="$scratch/virtual-cell.sock"
camera_sock="$scratch/camera.sock"
"$rhp" virtual-cell --iface "$cell_bus" --config "$cell" --control "$control" --scene-socket "$cell_sock" \
  --camera-socket "$camera_sock" --task-seed 3 --fifo-priority 70 >"$scratch/virtual_cell.log" 2>&1 &
arm_pid=$!
for _ in $(seq 1 100); do [[ -S "$cell_sock" && -S "$camera_sock" ]] && break; sleep 0.1; done
[[ -S "$cell_sock" && -S "$camera_sock" ]] ||
  fail "rhp virtual-cell did not come up: $(cat "$scratch/virtual_cell.log")"
"$rhpd" --config "$cell" --iface "$cell_bus" --socket "$sock" --rt-policy warn --scene-source virtual-cell \
  --virtual-cell-socket "$cell_sock" --camera-source socket --camera-socket "$camera_sock" \
  >"$scratch/rhpd_cell.log" 2>&1 &
daemon_pid=$!
wait_for 30 "j['state'] == 'idle'" || fail "rhpd (virtual cell) not ready: $last"
grep -q "scenes from the camera perception (socket:$camera_sock) of the virtual cell at $cell_sock" \
  "$scratch/rhpd_cell.log" || fail "rhpd does not say it sees the virtual cell through its camera"
"$rhp" cell start --socket "$sock" >/dev/null 2>&1 || fail "start refused (virtual cell)"
wait_for 200 "j['tasks']['started'] == 1 and j['tasks']['current'] is None" ||
  fail "the virtual cell's task did not end: $last"
outcome=$(field "$last" "j['tasks']['last']['outcome']")
echo "virtual cell: task 0 $outcome after $(field "$last" "j['tasks']['last']['actions']") actions"
case "$outcome" in success | dropped | timeout) ;; *) fail "virtual cell task ended '$outcome'" ;; esac
[[ $(field "$last" "j['perception']['frames'] >= 10 and j['perception']['failure'] == ''") == "True" ]] ||
  fail "the virtual cell's frames must have been perceived: $(field "$last" "j['perception']")"
kill -TERM "$daemon_pid"
expect_exit 30 0 "SIGTERM (virtual cell)"

# --- a stalled control loop under the notify protocol: quick stop, keep-alives withheld, exit 4
notify2="$scratch/notify2.sock"
notify_listener "$notify2" "$scratch/notify2.txt" 8 all &
notify2_pid=$!
for _ in $(seq 1 100); do [[ -S "$notify2" ]] && break; sleep 0.1; done
NOTIFY_SOCKET="$notify2" WATCHDOG_USEC=400000 \
  "$rhpd" --config "$cell" --iface "$cell_bus" --socket "$sock" --rt-policy warn --scene-source virtual-cell \
  --virtual-cell-socket "$cell_sock" >"$scratch/rhpd_stall.log" 2>&1 &
daemon_pid=$!
wait_for 30 "j['state'] == 'idle'" || fail "rhpd (stall) not ready: $last"
"$rhp" cell start --socket "$sock" >/dev/null 2>&1 || fail "start refused (stall)"
wait_for 60 "j['arm']['all_enabled'] and j['tasks']['current'] is not None" || fail "arm not enabled (stall): $last"
reply=$(inject stall-loop 3000)
[[ $(field "$reply" "j['ok']") == "True" ]] || fail "inject stall-loop refused: $reply"
expect_exit 20 4 "its control loop stalled"
wait "$notify2_pid" 2>/dev/null
grep -q "control loop stalled" "$scratch/rhpd_stall.log" || fail "the stall is not in the log"
grep -q "STATUS=control loop stalled" "$scratch/notify2.txt" || fail "no stall status to systemd"
# No keep-alive after the stall was reported (systemd's watchdog would then act).
after=$(awk '/STATUS=control loop stalled/ { seen = 1; next } seen && /WATCHDOG=1/ { n++ } END { print n + 0 }' "$scratch/notify2.txt")
[[ "$after" == "0" ]] || fail "$after watchdog keep-alives after the stall"
"$rhp" virtual-arm --control "$control" --send status >"$scratch/arm_after_stall.txt" 2>&1
grep -q "402 operation enabled" "$scratch/arm_after_stall.txt" &&
  fail "a drive stayed enabled after the stalled loop: $(cat "$scratch/arm_after_stall.txt")"
echo "stalled loop: exit $code, $(grep -c "WATCHDOG=1" "$scratch/notify2.txt") keep-alives before the stall, none after"

if ((failures > 0)); then
  echo "rhpd end-to-end: $failures failure(s); logs in $scratch"
  exit 1
fi
echo "rhpd end-to-end: all checks passed"
