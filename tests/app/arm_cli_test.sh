#!/usr/bin/env bash
# End-to-end test of the bring-up tool: `rhp arm` against `rhp virtual-arm` on a loopback bus.
# Checks exit codes and what the tool prints: status after boot, a refused Cartesian move from the
# power-on pose, home, a move that ends at the commanded pose, a refused unreachable move, and a
# bad config refused with its key.
# The standalone rhp-virtual-arm (the same drive side without the planner) is checked to serve a
# bus the same way and to refuse bad input alike.
#   arm_cli_test.sh <rhp binary> <cell.yaml> <scratch dir> <rhp-virtual-arm binary>
set -u
rhp=$1
shipped_cell=$2
scratch=$3
standalone_arm=$4
mkdir -p "$scratch"
# The shipped cell supervises tightly (TPDO timeout 3 cycles = 12 ms, heartbeat 50 ms), right for
# the robot. Here the virtual arm is an ordinary process on a shared, possibly sanitizer-slowed
# machine; this test is about the tool's behaviour, so it widens the supervision windows.
cell="$scratch/cell.yaml"
sed -e 's/pdo_timeout_cycles: [0-9]*/pdo_timeout_cycles: 25/' \
    -e 's/heartbeat_timeout_ms: [0-9]*/heartbeat_timeout_ms: 250/' "$shipped_cell" >"$cell"
grep -q "pdo_timeout_cycles: 25" "$cell" || { echo "FAIL: could not derive the test cell"; exit 1; }
bus="loop:armcli-$$"
failures=0

fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

"$rhp" virtual-arm --iface "$bus" --config "$cell" --seconds 120 >"$scratch/virtual_arm.log" 2>&1 &
arm_pid=$!
trap 'kill $arm_pid 2>/dev/null; wait $arm_pid 2>/dev/null' EXIT
sleep 0.5

run() {  # <expected exit> <output file> <args...>
  local expected=$1 out=$2
  shift 2
  timeout 60 "$rhp" arm --iface "$bus" --config "$cell" "$@" >"$out" 2>&1
  local code=$?
  [[ $code -eq $expected ]] || fail "rhp arm $* exited $code, expected $expected (output in $out)"
}

run 0 "$scratch/status.txt" status
grep -q "master: operational" "$scratch/status.txt" || fail "status: master not operational"
for joint in shoulder elbow wrist lift gripper; do
  grep -qE "^ +$joint +node" "$scratch/status.txt" || fail "status: no line for $joint"
done
grep -qE "lift +node +4 +switch on disabled +200000 counts" "$scratch/status.txt" ||
  fail "status: lift must report its real position (200000 counts), not a default"
grep -qE "node +[0-9]+ +unknown" "$scratch/status.txt" && fail "status printed a drive in an unknown state"

run 1 "$scratch/move_from_power_on.txt" move 0.1 0.05 0.3
grep -q "run \`rhp arm home\` first" "$scratch/move_from_power_on.txt" ||
  fail "a move from the power-on pose must be refused with a hint"

run 0 "$scratch/home.txt" home
grep -q "(in workspace)" "$scratch/home.txt" || fail "home: tool not in the workspace afterwards"

run 0 "$scratch/move.txt" move 0.1 0.05 0.3 --jaw closed
grep -qE "tool: x 0\.100[0-9] m  y 0\.0(49[5-9]|50[0-5])[0-9]* m  yaw 0\.(29[5-9]|30[0-5])" "$scratch/move.txt" ||
  fail "move: tool did not end at (0.1, 0.05, 0.3): $(grep tool: "$scratch/move.txt")"
grep -qE "gripper +node +5 .* 0\.00[0-9]+ m" "$scratch/move.txt" || fail "move: jaw not closed"

run 1 "$scratch/unreachable.txt" move 0.9 0.0 0.0
grep -qi "refused\|outside" "$scratch/unreachable.txt" || fail "unreachable move not refused"

sed 's/bitrate: 1000000/bitrate: 12345/' "$cell" >"$scratch/bad_cell.yaml"
timeout 30 "$rhp" arm --iface "$bus" --config "$scratch/bad_cell.yaml" status >"$scratch/bad.txt" 2>&1
code=$?
[[ $code -ne 0 ]] || fail "a bad cell config must be refused"
grep -q "bitrate" "$scratch/bad.txt" || fail "the refusal must name the key: $(cat "$scratch/bad.txt")"

# The standalone virtual arm on a bus of its own: `rhp arm status` sees its five drives.
bus2="loop:armcli-standalone-$$"
"$standalone_arm" --iface "$bus2" --config "$cell" --seconds 60 >"$scratch/standalone_arm.log" 2>&1 &
standalone_pid=$!
trap 'kill $arm_pid $standalone_pid 2>/dev/null; wait 2>/dev/null' EXIT
sleep 0.5
timeout 60 "$rhp" arm --iface "$bus2" --config "$cell" status >"$scratch/standalone_status.txt" 2>&1 ||
  fail "rhp arm status against rhp-virtual-arm failed: $(tail -3 "$scratch/standalone_status.txt")"
[[ $(grep -cE "^ +(shoulder|elbow|wrist|lift|gripper) +node" "$scratch/standalone_status.txt") -eq 5 ]] ||
  fail "rhp-virtual-arm: status must list five drives: $(cat "$scratch/standalone_status.txt")"
kill "$standalone_pid" 2>/dev/null
wait "$standalone_pid" 2>/dev/null
timeout 30 "$standalone_arm" --iface "$bus2" --config "$scratch/bad_cell.yaml" --seconds 1 \
  >"$scratch/standalone_bad.txt" 2>&1
code=$?
[[ $code -ne 0 ]] || fail "rhp-virtual-arm must refuse a bad cell config"
grep -q "bitrate" "$scratch/standalone_bad.txt" ||
  fail "rhp-virtual-arm's refusal must name the key: $(cat "$scratch/standalone_bad.txt")"
timeout 30 "$standalone_arm" --send status >"$scratch/standalone_send.txt" 2>&1
[[ $? -eq 2 ]] || fail "rhp-virtual-arm --send without --control must exit 2"

if ((failures > 0)); then
  echo "$failures check(s) failed"
  exit 1
fi
echo "arm CLI: all checks passed"
