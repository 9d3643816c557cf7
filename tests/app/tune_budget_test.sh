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
# Bad options are refused before anything runs, naming the option.
"$rhp" tune-budget --tasks 0 >"$out/bad.txt" 2>&1 && { echo "FAIL: --tasks 0 accepted"; exit 1; }
grep -q -- "--tasks" "$out/bad.txt" || { echo "FAIL: --tasks 0 not named: $(cat "$out/bad.txt")"; exit 1; }
"$rhp" tune-budget --tasks 1 --leads -5 >"$out/bad2.txt" 2>&1 && { echo "FAIL: --leads -5 accepted"; exit 1; }
grep -q -- "--leads" "$out/bad2.txt" || { echo "FAIL: --leads -5 not named: $(cat "$out/bad2.txt")"; exit 1; }
echo "tune-budget end-to-end: passed"
