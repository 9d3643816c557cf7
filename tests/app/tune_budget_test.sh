#!/usr/bin/env bash
# `rhp tune-budget` end to end on two candidates with one task each: the CSV, JSON and PNG are
# written, every candidate's figures add up (each task ends in exactly one way, the end-to-end
# latency's best <= p50 <= p99 <= worst, one latency sample per executed action at most), the
# recommendation is one of the candidates and meets the stated rule, and bad options are refused
# with the option named.
#   tune_budget_test.sh <rhp binary> <scratch dir>
set -u
rhp=$1
out=$2
rm -rf "$out"
mkdir -p "$out"
# The drives and the daemon are ordinary processes on a shared, possibly loaded machine: widen the
# supervision windows of both sides (as the rhpd end-to-end test does); this test is about the
# tuning, not the bus.
cell="$out/cell.yaml"
sed -e 's/pdo_timeout_cycles: [0-9]*/pdo_timeout_cycles: 25/' \
    -e 's/^  heartbeat_timeout_ms: [0-9]*/  heartbeat_timeout_ms: 250/' \
    -e 's/master_heartbeat_timeout_ms: [0-9]*/master_heartbeat_timeout_ms: 500/' \
    "$(dirname "$0")/../../config/cell.yaml" >"$cell"
grep -q "master_heartbeat_timeout_ms: 500" "$cell" || { echo "FAIL: could not derive the test cell"; exit 1; }
# With a live confirmation of the recommendation on one new task: exit 0 when it held, 3 when not
# (one task on a shared machine may go either way; the verdict must agree with its figures).
timeout 500 "$rhp" tune-budget --tasks 1 --seed 3 --budgets 60,300 --leads 100 --tolerance 0.5 \
  --confirm-tasks 1 --cell "$cell" --out "$out/tune" >"$out/tune.log" 2>&1
code=$?
[[ $code -eq 0 || $code -eq 3 ]] || { echo "FAIL: rhp tune-budget exited $code"; tail -20 "$out/tune.log"; exit 1; }
for f in tune_budget.csv tune_budget.json tune_budget.png; do
  [[ -s "$out/tune/$f" ]] || { echo "FAIL: no $f"; exit 1; }
done
python3 - "$out/tune/tune_budget.json" "$out/tune/tune_budget.csv" "$code" <<'PY' || exit 1
import csv, json, sys
r = json.load(open(sys.argv[1]))
rows = list(csv.DictReader(open(sys.argv[2])))
c = r["candidates"]
assert len(c) == 2 and len(rows) == 2, (len(c), len(rows))
assert sorted(x["budget_ms"] for x in c) == [60, 300], c
for x in c:
    assert x["tasks"] == 1, x
    assert x["successes"] + x["dropped"] + x["timed_out"] + x["aborted"] == 1, x
    assert 0 <= x["success_rate"] <= 1 and 0 <= x["idle_fraction"], x
    assert x["decisions"] >= 1 and x["latency_samples"] >= 1, x
    assert x["latency_samples"] <= x["decisions"], x
    assert x["e2e_best_ms"] <= x["e2e_p50_ms"] <= x["e2e_p99_ms"] <= x["e2e_worst_ms"], x
    assert x["e2e_best_ms"] > 0, x
best = max(x["success_rate"] for x in c)
rec = r["recommended"]
assert rec in c, rec
assert rec["success_rate"] >= best - r["tolerance"] - 1e-9, (rec, best)
cheaper = [x for x in c if x["budget_ms"] < rec["budget_ms"]
           and x["success_rate"] >= best - r["tolerance"] - 1e-9
           and x["miss_rate"] <= r["max_miss_rate"]]
assert not cheaper or rec["miss_rate"] > r["max_miss_rate"], ("a cheaper candidate qualifies", cheaper)
assert "budget" in r["why"] and "lead" in r["why"], r["why"]
print("tune-budget:", r["why"])
k = r["confirmation"]
assert k["seed"] == 3 + 1000 and k["run"]["tasks"] == 1, k
assert k["run"]["budget_ms"] == rec["budget_ms"] and k["run"]["lead_ms"] == rec["lead_ms"], k
assert k["e2e_p50_predicted_ms"] == rec["e2e_p50_ms"], k
assert k["quality_held"] == (k["success_rate_live"] >= rec["success_rate"] - r["tolerance"] - 1e-9), k
err = (k["e2e_p50_live_ms"] - rec["e2e_p50_ms"]) / rec["e2e_p50_ms"]
assert abs(err - k["e2e_p50_error"]) < 1e-9, k
assert k["latency_held"] == (abs(err) <= 0.1), k
assert k["held"] == (k["quality_held"] and k["latency_held"]), k
assert (sys.argv[3] == "0") == k["held"], ("exit code and verdict disagree", sys.argv[3], k)
print("confirmation:", "held" if k["held"] else "did not hold", f"p50 error {err:+.1%}")
PY
# The session form, on the session the 60 ms candidate recorded (rhpd ran with
# --replan-budget-ms 60 --lead-ms 100 over the cell file: the manifest's overrides say so).
session=$(ls -d "$out/tune/budget_60_lead_100/sessions/"*/ | head -1)
[[ -n "$session" && -f "$session/manifest.json" ]] || { echo "FAIL: the 60 ms candidate recorded no session"; exit 1; }
timeout 400 "$rhp" tune-budget "$session" --budgets 20,60,300 --leads 50,100 --eval-rollouts 8 \
  --out "$out/session" >"$out/session.log" 2>&1 ||
  { echo "FAIL: rhp tune-budget SESSION exited $?"; tail -20 "$out/session.log"; exit 1; }
for f in tune_budget.csv tune_budget.json tune_budget.png; do
  [[ -s "$out/session/$f" ]] || { echo "FAIL: the session form wrote no $f"; exit 1; }
done
python3 - "$out/session/tune_budget.json" "$out/session/tune_budget.csv" <<'PY' || exit 1
import csv, json, sys
r = json.load(open(sys.argv[1]))
rows = list(csv.DictReader(open(sys.argv[2])))
c = r["candidates"]
assert len(c) == 6 and len(rows) == 6, (len(c), len(rows))
rec = r["recorded"]
assert rec["budget_ms"] == 60 and rec["lead_ms"] == 100, ("the manifest's overrides were not applied", rec)
assert [x["recorded"] for x in c].count(True) == 1, c
own = next(x for x in c if x["recorded"])
assert own["budget_ms"] == 60 and own["lead_ms"] == 100, own
n = r["decisions"]
assert n >= 1 and n == r["ask_ahead_decisions"] + r["actual_decisions"], r
assert r["actual_decisions"] >= 1, "a task's first decision is planned from the actual scene"
for x in c:
    assert x["decisions"] == n, x
    assert 0 <= x["changed"] <= n and 0 <= x["fallbacks"] <= n and 0 <= x["planner_misses"] <= n, x
    assert x["e2e_best_ms"] <= x["e2e_p50_ms"] <= x["e2e_p99_ms"] <= x["e2e_worst_ms"], x
    assert -1.0 <= x["quality"] <= 1.0 and x["quality_se"] >= 0, x
by = {(x["budget_ms"], x["lead_ms"]): x for x in c}
for lead in (50, 100):
    # A smaller budget leaves the decisions from the actual scene fewer roll-outs and less time:
    # never more work, never a later start.
    assert by[(20, lead)]["mean_rollouts"] <= by[(60, lead)]["mean_rollouts"] <= by[(300, lead)]["mean_rollouts"], lead
    assert by[(20, lead)]["e2e_best_ms"] <= by[(60, lead)]["e2e_best_ms"] <= by[(300, lead)]["e2e_best_ms"], lead
# At the recorded budget and lead the timeline model predicts the recorded latencies.
assert abs(own["e2e_p50_ms"] - rec["e2e_p50_ms"]) <= 0.1 * rec["e2e_p50_ms"], (own, rec)
best = max(x["quality"] for x in c)
pick = r["recommended"]
assert pick in c and pick["quality"] >= best - r["tolerance"] - 1e-9, (pick, best)
cheaper = [x for x in c if x["budget_ms"] < pick["budget_ms"]
           and x["quality"] >= best - r["tolerance"] - 1e-9 and x["miss_rate"] <= r["max_miss_rate"]]
assert not cheaper or pick["miss_rate"] > r["max_miss_rate"], ("a cheaper candidate qualifies", cheaper)
print(f"tune-budget SESSION: {n} decisions ({r['ask_ahead_decisions']} asked ahead); recorded p50 "
      f"{rec['e2e_p50_ms']:.0f} ms, predicted {own['e2e_p50_ms']:.0f} ms; {r['why']}")
PY
# A session recorded before the actions' planned ends were: refused, naming the file and offset.
old_session="$out/old_session"
rm -rf "$old_session" && cp -r "$session" "$old_session"
python3 - "$old_session" <<'PY' || exit 1
# Rewrites decision.rec without stamps.action_end_ns, framing and CRC32C as
# docs/session-format.md specifies.
import json, struct, sys
table = []
for i in range(256):
    c = i
    for _ in range(8):
        c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
    table.append(c)
def crc32c(b):
    c = 0xFFFFFFFF
    for x in b:
        c = table[(c ^ x) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF
assert crc32c(b"123456789") == 0xE3069283
path = sys.argv[1] + "/decision.rec"
data = open(path, "rb").read()
out, at, rewritten = bytearray(data[:32]), 32, 0
while at + 24 <= len(data):
    sync, length, typ, flags, stamp = struct.unpack_from("<IIHHq", data, at)
    payload = data[at + 24: at + 24 + length]
    if typ == 2:
        j = json.loads(payload)
        if j["stamps"].pop("action_end_ns", None) is not None:
            rewritten += 1
        payload = json.dumps(j).encode()
    head = struct.pack("<IIHHq", sync, len(payload), typ, flags, stamp)
    out += head + struct.pack("<I", crc32c(head)) + payload + struct.pack("<I", crc32c(payload))
    at += 24 + length + 4
assert rewritten > 0, "no stage record had action_end_ns"
open(path, "wb").write(bytes(out))
PY
"$rhp" tune-budget "$old_session" --budgets 60 --leads 100 --out "$out/old" >"$out/old.log" 2>&1 &&
  { echo "FAIL: a session without action ends was tuned"; exit 1; }
grep -q "decision.rec: offset [0-9]*: the session was recorded without the actions' planned ends" "$out/old.log" ||
  { echo "FAIL: the refusal does not name the file and offset: $(cat "$out/old.log")"; exit 1; }
"$rhp" tune-budget "$session" --tasks 1 >"$out/both.txt" 2>&1 && { echo "FAIL: SESSION and --tasks accepted together"; exit 1; }
grep -q "either a SESSION" "$out/both.txt" || { echo "FAIL: SESSION with --tasks not explained: $(cat "$out/both.txt")"; exit 1; }

# Bad options are refused before anything runs, naming the option.
"$rhp" tune-budget --tasks 0 >"$out/bad.txt" 2>&1 && { echo "FAIL: --tasks 0 accepted"; exit 1; }
grep -q -- "--tasks" "$out/bad.txt" || { echo "FAIL: --tasks 0 not named: $(cat "$out/bad.txt")"; exit 1; }
"$rhp" tune-budget --tasks 1 --leads -5 >"$out/bad2.txt" 2>&1 && { echo "FAIL: --leads -5 accepted"; exit 1; }
grep -q -- "--leads" "$out/bad2.txt" || { echo "FAIL: --leads -5 not named: $(cat "$out/bad2.txt")"; exit 1; }
echo "tune-budget end-to-end: passed"
