#!/usr/bin/env bash
# The demo job end to end with one task: `rhp demo` must leave a summary.json whose figures add
# up (every task ends in exactly one way, rates within [0, 1], the loop ran, the scene came from
# camera perception of frames served by the virtual cell), a video, and the daemon's recorded
# session under <out>/sessions/, which `rhp session check` accepts, with the camera's frames and
# their perception in it.
#   demo_test.sh <rhp binary> <scratch dir>
set -u
rhp=$1
out=$2
rm -rf "$out"
timeout 300 "$rhp" demo --tasks 1 --seed 3 --out "$out" >"$out.log" 2>&1
code=$?
[[ $code -eq 0 ]] || { echo "FAIL: rhp demo exited $code"; tail -20 "$out.log"; exit 1; }
python3 - "$out/summary.json" <<'PY' || exit 1
import json, sys
s = json.load(open(sys.argv[1]))
need = ["tasks", "successes", "success_rate", "eval_success_rate", "idle_fraction",
        "planner_misses", "loop_p99_us", "overruns"]
missing = [k for k in need if k not in s]
assert not missing, f"summary.json lacks {missing}"
assert s["tasks"] == 1, s
ends = s["successes"] + s["dropped"] + s["timed_out"] + s["aborted"]
assert ends == 1, f"the task must end in exactly one way: {s}"
assert 0.0 <= s["success_rate"] <= 1.0 and 0.0 <= s["eval_success_rate"] <= 1.0, s
assert s["planner_decisions"] >= 1 and s["loop_p99_us"] > 0, s
assert s["rhpd_exit"] == 0, s
p = s["perception"]
assert s["observation"] == "camera" and p is not None, s
assert p["camera"].startswith("socket:"), p
assert p["frames"] >= 10 and p["failure"] == "", p
assert 0 < p["calibration_rms_px"] < 2.0, p
print("demo summary:", json.dumps(s))
PY
[[ -s "$out/videos/task_0.avi" ]] || { echo "FAIL: no video of task 0"; exit 1; }
sessions=("$out"/sessions/*/)
[[ ${#sessions[@]} -eq 1 && -f "${sessions[0]}manifest.json" ]] ||
  { echo "FAIL: expected one recorded session under $out/sessions"; ls -la "$out/sessions"; exit 1; }
"$rhp" session check "${sessions[0]}" --json >"$out/session_check.json" ||
  { echo "FAIL: rhp session check refused the demo's session"; cat "$out/session_check.json"; exit 1; }
python3 - "$out/session_check.json" <<'PY' || exit 1
import json, sys
r = json.load(open(sys.argv[1]))
assert r["ok"] and r["closed_cleanly"], r
for stream in ("scene", "decision", "telemetry", "command", "events", "camera"):
    assert r["streams"][stream]["records"] >= 1, (stream, r["streams"][stream])
# Every perceived frame is recorded beside the scenes the executive took: more scene records
# than decisions.
assert r["streams"]["scene"]["records"] > r["streams"]["decision"]["records"], r
print("demo session:", {k: v["records"] for k, v in r["streams"].items()})
PY
# The stage timing of every executed action (decision stream type 2, frame capture to first
# setpoint) and the session's histograms of them (type 3, once at the close).
"$rhp" session dump "${sessions[0]}" decision >"$out/decision_dump.txt" ||
  { echo "FAIL: rhp session dump refused the decision stream"; exit 1; }
python3 - "$out/decision_dump.txt" "$out/summary.json" <<'PY' || exit 1
import json, sys
stages, summaries = [], []
for line in open(sys.argv[1]):
    offset, kind, stamp, payload = line.split(" ", 3)
    if kind == "2":
        stages.append(json.loads(payload))
    elif kind == "3":
        summaries.append(json.loads(payload))
actions = json.load(open(sys.argv[2]))["planner_decisions"]
assert stages, "no stage timing recorded"
for st in stages:
    t, d = st["stamps"], st["durations_ns"]
    assert "capture_ns" in t and "perception" in d, ("seen through the camera", st)
    assert t["capture_ns"] <= t["perceived_ns"] <= t["observed_ns"] <= t["requested_ns"], st
    assert t["published_ns"] <= t["first_setpoint_ns"], st
    assert d["end_to_end"] == t["first_setpoint_ns"] - t["capture_ns"], st
assert len(summaries) == 1, f"one histogram record at the close, got {len(summaries)}"
h = summaries[0]
assert h["end_to_end"]["count"] == len(stages), (h["end_to_end"]["count"], len(stages))
assert h["end_to_end"]["p50_ns"] <= h["end_to_end"]["p99_ns"] <= h["end_to_end"]["max_ns"], h
print("stage timing:", len(stages), "actions; end-to-end p50 %.1f ms" % (h["end_to_end"]["p50_ns"] / 1e6),
      "perception p50 %.1f ms" % (h["perception"]["p50_ns"] / 1e6))
PY
echo "demo end-to-end: passed"
