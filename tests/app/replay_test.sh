#!/usr/bin/env bash
# `rhp replay` on a real session: `rhp demo` with one task records one through rhpd (camera
# perception, the virtual cell), which must replay with every decision identical and every
# frame perceived again; a changed roll-out count must be reported consistently; --start/--end
# must select the decisions stamped in the window; --rate 4 must take about a quarter of the
# recorded span; --loop must repeat until interrupted; the CAN log's frames must go out on a bus
# and decode to the drives' states; a damaged decision record must be
# refused naming the file and offset (exit 1) and bad options named (exit 2).
#   replay_test.sh <rhp binary> <scratch dir>
set -u
rhp=$1
out=$2
rm -rf "$out"
mkdir -p "$out"
fail() {
  echo "FAIL: $*"
  exit 1
}
# The drives and the daemon are ordinary processes on a shared, possibly loaded machine: widen the
# supervision windows of both sides (as the rhpd end-to-end test does), so that a stall of the
# machine does not end the recorded task with a bus fault; this test is about the replay.
cell="$out/cell.yaml"
sed -e 's/pdo_timeout_cycles: [0-9]*/pdo_timeout_cycles: 25/' \
    -e 's/^  heartbeat_timeout_ms: [0-9]*/  heartbeat_timeout_ms: 250/' \
    -e 's/master_heartbeat_timeout_ms: [0-9]*/master_heartbeat_timeout_ms: 500/' \
    "$(dirname "$0")/../../config/cell.yaml" >"$cell"
grep -q "master_heartbeat_timeout_ms: 500" "$cell" || fail "could not derive the test cell"
timeout 300 "$rhp" demo --tasks 1 --seed 3 --cell "$cell" --out "$out/demo" >"$out/demo.log" 2>&1 ||
  { tail -20 "$out/demo.log"; fail "rhp demo exited $?"; }

sessions=("$out"/demo/sessions/*/)
[[ ${#sessions[@]} -eq 1 ]] || fail "expected one session under $out/demo/sessions"
session=${sessions[0]%/}

# 1. The recorded search, decision by decision, and the frames through perception.
"$rhp" replay "$session" --json "$out/same.json" >"$out/same.log" 2>&1 ||
  { cat "$out/same.log"; fail "replay exited $?"; }
python3 - "$out/same.json" <<'PY' || exit 1
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
total = lines[-1]
decisions = [l for l in lines[:-1]]
assert total["total"] and total["decisions"] == len(decisions) >= 1, total
assert total["identical"] == total["decisions"] and total["changed"] == 0, total
assert all(d["identical"] and d["value_difference"] == 0.0 for d in decisions), decisions
assert total["session_s"] > 1.0 and total["wall_s"] > 0.0, total
assert total["perception"] == "replayed" and total["frames"] >= 10, total
assert 0 <= total["trust_mismatches"] <= total["frames"], total
assert total["frame_pose_diff_p95_mm"] < 5.0, total
print("replay:", {k: total[k] for k in ("decisions", "identical", "frames",
      "frame_pose_diff_p50_mm", "frame_pose_diff_p95_mm", "trust_mismatches", "session_s",
      "wall_s")})
PY

# 1a. Three decisions at a time on their own planners: the same verdicts, in recorded order.
"$rhp" replay "$session" --streams decision --workers 3 --json "$out/workers.json" \
  >"$out/workers.log" 2>&1 || { cat "$out/workers.log"; fail "replay --workers 3 exited $?"; }
python3 - "$out/workers.json" "$out/same.json" <<'PY' || exit 1
import json, sys
def verdicts(path):
    return [(l["request_id"], l["identical"], l["replayed_value"], l["replayed_action"])
            for l in map(json.loads, open(path)) if not l.get("total")]
three, one = verdicts(sys.argv[1]), verdicts(sys.argv[2])
assert three == one, "--workers 3 changed the verdicts or their order"
print(f"--workers 3: {len(three)} verdicts as with the default, in the same order")
PY

# 1b. --frames acted: only the frames the executed actions were planned on are perceived again.
"$rhp" replay "$session" --frames acted --streams camera,scene,events,decision --rollouts 0 \
  --json "$out/acted.json" >"$out/acted.log" 2>&1 || { cat "$out/acted.log"; fail "replay --frames acted exited $?"; }
python3 - "$out/acted.json" "$out/same.json" <<'PY' || exit 1
import json, sys
acted = json.loads(open(sys.argv[1]).read().splitlines()[-1])
every = json.loads(open(sys.argv[2]).read().splitlines()[-1])
assert acted["perception"] == "replayed", acted
assert 1 <= acted["frames"] < every["frames"], (acted["frames"], every["frames"])
assert acted["frames"] <= every["decisions"], "at most one acted-on frame per executed action"
print(f"--frames acted: {acted['frames']} of {every['frames']} frames perceived again")
PY

# 1c. The session as MCAP: every stream a channel, the DDS samples as cdr with their omgidl schema.
"$rhp" session export "$session" --mcap "$out/session.mcap" >"$out/export.log" 2>&1 ||
  { cat "$out/export.log"; fail "session export --mcap exited $?"; }
python3 - "$out/session.mcap" "$session" <<'PY' || exit 1
import struct, sys
data = open(sys.argv[1], "rb").read()
magic = b"\x89MCAP0\r\n"
assert data[:8] == magic and data[-8:] == magic, "MCAP magic"
schemas, channels, messages = {}, {}, {}
def records(buf, at, end):
    while at < end:
        op, n = struct.unpack_from("<BQ", buf, at)
        yield op, buf[at + 9: at + 9 + n]
        at += 9 + n
def string(b, at):
    n, = struct.unpack_from("<I", b, at)
    return b[at + 4: at + 4 + n].decode(), at + 4 + n
def visit(op, body):
    if op == 0x03:
        sid, = struct.unpack_from("<H", body, 0)
        name, at = string(body, 2)
        enc, at = string(body, at)
        n, = struct.unpack_from("<I", body, at)
        schemas[sid] = (name, enc, body[at + 4: at + 4 + n])
    elif op == 0x04:
        cid, sid = struct.unpack_from("<HH", body, 0)
        topic, at = string(body, 4)
        enc, at = string(body, at)
        channels[cid] = (topic, enc, sid)
    elif op == 0x05:
        cid, = struct.unpack_from("<H", body, 0)
        messages.setdefault(cid, []).append(body[22:])
    elif op == 0x06:  # a chunk: its records, uncompressed
        at = 8 + 8 + 8 + 4
        comp, at = string(body, at)
        assert comp == "", "compressed chunk"
        n, = struct.unpack_from("<Q", body, at)
        for o, b in records(body, at + 8, at + 8 + n):
            visit(o, b)
for op, body in records(data, 8, len(data) - 8):
    if op == 0x02:
        break  # data end: the summary repeats schemas and channels
    visit(op, body)
topics = {t: (enc, schemas.get(sid)) for cid, (t, enc, sid) in channels.items()}
for t in ("/camera", "/scene", "/decision", "/telemetry", "/events", "/can"):
    assert t in topics, (t, sorted(topics))
dds = {t: v for t, v in topics.items() if t.startswith("/dds/")}
assert {"/dds/SceneState", "/dds/ArmTelemetry", "/dds/Health"} <= set(dds), sorted(topics)
idl = open(sys.argv[2] + "/dds.rec", "rb").read()
for t, (enc, schema) in dds.items():
    name, schema_enc, text = schema
    assert enc == "cdr" and schema_enc == "omgidl" and name == "rhp_dds::" + t[5:], (t, enc, schema_enc, name)
    assert b"module rhp_dds" in text and text in idl, t
counts = {channels[c][0]: len(m) for c, m in messages.items()}
for cid, ms in messages.items():
    if channels[cid][0].startswith("/dds/"):
        assert all(m[:2] == b"\x00\x01" and len(m) % 4 == 0 for m in ms), "CDR_LE, padded to 4"
print("MCAP:", {t: counts.get(t, 0) for t in sorted(topics)})
PY

# 2. Another roll-out count: a changed search, reported consistently.
"$rhp" replay "$session" --rollouts 2 --streams decision --json "$out/two.json" >"$out/two.log" 2>&1 ||
  { cat "$out/two.log"; fail "replay --rollouts 2 exited $?"; }
python3 - "$out/two.json" <<'PY' || exit 1
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
total = lines[-1]
assert total["search_changed"], total
assert total["changed"] + total["identical"] == total["decisions"] == len(lines) - 1, total
assert total["changed"] == sum(1 for l in lines[:-1] if not l["identical"]), total
assert all(l["replayed_rollouts"] == 2 for l in lines[:-1] if not l["replayed_fallback"]), lines
PY

# 3. A window: the decisions stamped in it, and only those.
"$rhp" session dump "$session" decision >"$out/decisions.txt" || fail "session dump"
start=$(python3 -c "import json;print(json.load(open('$session/manifest.json'))['clock']['start_runtime_ns'])")
window=$(python3 - "$out/decisions.txt" "$start" <<'PY'
import sys
start = int(sys.argv[2])
# Type 1 records are decisions (the stream also holds other record types).
stamps = [int(l.split(" ", 3)[2]) for l in open(sys.argv[1]) if l.split(" ", 3)[1] == "1"]
s = [(t - start) / 1e9 for t in stamps]
# From between decisions 1 and 2 to between 3 and 4 (or the end): decisions 2 and 3.
a = (s[1] + s[2]) / 2 if len(s) > 2 else s[0] / 2
b = (s[3] + s[4]) / 2 if len(s) > 4 else s[-1] + 1
print(a, b, sum(1 for t in s if a <= t <= b))
PY
)
read -r from to expected <<<"$window"
"$rhp" replay "$session" --start "$from" --end "$to" --streams decision --json "$out/window.json" \
  >"$out/window.log" 2>&1 || { cat "$out/window.log"; fail "replay --start --end exited $?"; }
python3 - "$out/window.json" "$expected" <<'PY' || exit 1
import json, sys
total = json.loads(open(sys.argv[1]).read().splitlines()[-1])
assert total["decisions"] == int(sys.argv[2]), (total, sys.argv[2])
assert total["identical"] == total["decisions"], total  # a decision replays alone
PY

# 4. Paced at 4x real time: about a quarter of the recorded span.
"$rhp" replay "$session" --rate 4 --end 8 --streams telemetry,events --json "$out/rate.json" >/dev/null 2>&1 ||
  fail "replay --rate 4 exited $?"
python3 - "$out/rate.json" <<'PY' || exit 1
import json, sys
total = json.loads(open(sys.argv[1]).read().splitlines()[-1])
quarter = total["session_s"] / 4
assert 0.8 * quarter <= total["wall_s"] <= 1.3 * quarter + 0.3, total
print(f"--rate 4: {total['session_s']:.2f} s recorded in {total['wall_s']:.2f} s")
PY

# 5. --loop repeats the window until interrupted, then reports.
# The interrupt is sent once two passes are reported, however slow the machine.
"$rhp" replay "$session" --loop --streams events --json "$out/loop.json" >/dev/null 2>"$out/loop.err" &
loop_pid=$!
for _ in $(seq 1 600); do
  grep -q "pass 2 done" "$out/loop.err" 2>/dev/null && break
  kill -0 "$loop_pid" 2>/dev/null || break
  sleep 0.1
done
kill -INT "$loop_pid" 2>/dev/null
wait "$loop_pid"
code=$?
[[ $code -eq 0 ]] || fail "replay --loop interrupted exited $code"
python3 -c "
import json; t = json.loads(open('$out/loop.json').read().splitlines()[-1])
assert t['passes'] >= 2, t" || exit 1

# 5b. --pause (on the telemetry stream: hundreds of records): scripted steps play exactly their
# records, then quit; "resume" plays them all.
printf 'step 3\nstep 2\nquit\n' | "$rhp" replay "$session" --pause --streams telemetry \
  --json "$out/step.json" >/dev/null 2>"$out/step.err" || fail "replay --pause (steps) exited $?"
printf 'resume\n' | "$rhp" replay "$session" --pause --streams telemetry --json "$out/resume.json" \
  >/dev/null 2>&1 || fail "replay --pause (resume) exited $?"
python3 - "$out/step.json" "$out/resume.json" "$out/step.err" <<'PY' || exit 1
import json, sys
stepped = json.loads(open(sys.argv[1]).read().splitlines()[-1])
resumed = json.loads(open(sys.argv[2]).read().splitlines()[-1])
assert sum(stepped["records"].values()) == 5, stepped
assert sum(resumed["records"].values()) > 5, resumed
steps = [l for l in open(sys.argv[3]) if "step: telemetry record at" in l]
assert len(steps) == 5, steps
print(f"--pause: 5 steps played 5 records; resume played {sum(resumed['records'].values())}")
PY

# 6. The CAN log: the chosen identifiers back on a loopback bus, through the master's decoding.
"$rhp" replay "$session" --streams can,telemetry --can-ids 0x181-0x185,0x700-0x77f \
  --can-out "loop:replay-$$" --as-fast-as-possible --json "$out/can.json" >"$out/can.log" 2>&1 ||
  { cat "$out/can.log"; fail "replay --can-out exited $?"; }
python3 - "$out/can.json" "$session/can.log" <<'PY' || exit 1
import json, sys
total = json.loads(open(sys.argv[1]).read().splitlines()[-1])
ids = [int(l.split()[2].split("#")[0], 16) for l in open(sys.argv[2]) if l.strip()]
chosen = sum(1 for i in ids if 0x181 <= i <= 0x185 or 0x700 <= i <= 0x77f)
assert total["can_frames"] == chosen == total["can_sent"] > 0, (total["can_frames"], chosen)
drives = [d for d in total["drives"] if d["tpdos"] > 0]
assert len(drives) == 5, total["drives"]
assert all(any(s["state"] == "operation enabled" for s in d["states"]) for d in drives), drives
agreed = total["telemetry_all_enabled_agreed"] / total["telemetry_compared"]
assert agreed > 0.95, total
print(f"CAN: {chosen} frames out, all_enabled agrees in {agreed:.4f} of the cycles")
PY

# 7. A damaged decision record: refused, naming the file and the record's offset.
cp -r "$session" "$out/damaged"
second=$(sed -n 2p "$out/decisions.txt" | cut -d' ' -f1)
python3 - "$out/damaged/decision.rec" "$second" <<'PY'
import sys
path, offset = sys.argv[1], int(sys.argv[2]) + 24 + 10
data = bytearray(open(path, "rb").read())
data[offset] ^= 0x20
open(path, "wb").write(bytes(data))
PY
"$rhp" replay "$out/damaged" --streams decision >"$out/damaged.log" 2>&1
code=$?
[[ $code -eq 1 ]] || fail "a damaged session: exit $code, expected 1"
grep -q "$out/damaged/decision.rec: offset $second" "$out/damaged.log" ||
  { cat "$out/damaged.log"; fail "the error does not name the file and offset"; }

# 8. Bad options: exit 2, naming the option and value.
for bad in "--rollouts -1" "--rate 0" "--streams scene,vision" "--end 1 --start 2" "--budget-ms x" \
  "--can-ids 0x181,zz" "--map vcan0=can0"; do
  # shellcheck disable=SC2086
  "$rhp" replay "$session" $bad >"$out/bad.log" 2>&1
  code=$?
  [[ $code -eq 2 ]] || { cat "$out/bad.log"; fail "'$bad': exit $code, expected 2"; }
  grep -q -- "${bad%% *}" "$out/bad.log" || { cat "$out/bad.log"; fail "'$bad' not named"; }
done
echo "not a model" >"$out/other.pt"
"$rhp" replay "$session" --heuristic "$out/other.pt" >"$out/bad.log" 2>&1
[[ $? -eq 2 ]] && grep -q "recorded model_hash" "$out/bad.log" ||
  { cat "$out/bad.log"; fail "a model of another hash was not refused naming both"; }
echo "replay end-to-end: passed"
