#!/usr/bin/env bash
# The learning pipeline through the command line on a tiny task set (lone targets, 8 actions):
# rhp collect -> rhp train il -> rhp train ppo (1 iteration) -> resumed to 2 -> rhp eval of the
# resulting model on 2 held-out tasks -> RHP demonstrations guided by it and imitation of both
# directories (expert iteration) -> rhp table1 with it (continuous only, 2 tasks). Asserts the artefacts and their invariants (files exist and
# load, the CSV continues across the resume, losses are finite, the PNG is written), not a quality.
#   ppo_pipeline_test.sh <rhp binary> <scratch dir>
set -u
rhp=$1
out=$2
rm -rf "$out"
mkdir -p "$out"
cat >"$out/sim.yaml" <<'EOF'
task:
  min_clutter: 0
  max_clutter: 0
reward:
  max_actions: 8
EOF
cat >"$out/training.yaml" <<'EOF'
imitation:
  epochs: 3
  batch: 16
  validation_share: 0.0
ppo:
  episodes_per_iteration: 3
  epochs: 2
  batch: 8
  baseline_epochs: 1
  eval_tasks: 2
EOF
run() {
  local name=$1
  shift
  timeout 180 "$rhp" "$@" >"$out/$name.log" 2>&1
  local code=$?
  [[ $code -eq 0 ]] || { echo "FAIL: rhp $* exited $code"; tail -20 "$out/$name.log"; exit 1; }
}
common=(--config "$out/sim.yaml")
run collect collect "${common[@]}" --tasks 3 --seed 5 --max-expansions 400 --out "$out/demos" --quiet
run il train il "${common[@]}" --training-config "$out/training.yaml" --demos "$out/demos" \
  --out "$out/il.model" --quiet
run ppo train ppo "${common[@]}" --training-config "$out/training.yaml" --init "$out/il.model" \
  --out "$out/ppo" --iterations 1 --quiet
run resume train ppo "${common[@]}" --training-config "$out/training.yaml" --out "$out/ppo" \
  --iterations 2 --resume --quiet
grep -q "(resumed)" "$out/resume.log" || { echo "FAIL: the second run did not resume"; exit 1; }
run eval eval "${common[@]}" --tasks 2 --seed 31337 --planner none --greedy \
  --heuristic "$out/ppo/best.model" --json "$out/eval.json" --quiet
run eval_sampled eval "${common[@]}" --tasks 2 --seed 31337 --planner none \
  --heuristic "$out/ppo/best.model" --json "$out/eval_sampled.json" --quiet
# Expert iteration: RHP demonstrations guided by the PPO model, then imitation of both directories.
run xi collect "${common[@]}" --demonstrator rhp --heuristic "$out/ppo/best.model" --rollouts 2 \
  --horizon 2 --tasks 2 --seed 6 --out "$out/xi" --quiet
python3 - "$out/xi/collect_summary.json" "$out/ppo/best.model" <<'PY' || exit 1
import json, sys
j = json.load(open(sys.argv[1]))
assert j["demonstrator"] == "rhp" and j["tasks"] == 2, j
assert j["rhp"] == {"rollouts": 2, "horizon": 2, "view": "observed", "heuristic": sys.argv[2],
                    "failed_episodes": "kept"}, j
assert "rrt" not in j, j
PY
run xi_il train il "${common[@]}" --training-config "$out/training.yaml" --demos "$out/demos" \
  "$out/xi" --out "$out/xi.model" --quiet
[[ $(grep -c "demonstration records in" "$out/xi_il.log") -eq 2 ]] ||
  { echo "FAIL: train il did not read both directories"; cat "$out/xi_il.log"; exit 1; }
[[ -s "$out/xi.model" ]] || { echo "FAIL: no model from the two directories"; exit 1; }
if "$rhp" collect "${common[@]}" --tasks 3 --seed 6 --out "$out/xi" --quiet >"$out/mix.log" 2>&1; then
  echo "FAIL: RRT demonstrations were added to a directory of RHP demonstrations"
  exit 1
fi
grep -q "of the 'rhp' demonstrator .*not of the 'rrt' demonstrator" "$out/mix.log" ||
  { echo "FAIL: mixing demonstrators is not refused by name"; cat "$out/mix.log"; exit 1; }
if "$rhp" collect "${common[@]}" --demonstrator rhp --action-space discrete \
  --heuristic "$out/ppo/best.model" --tasks 1 --out "$out/xi_bad" --quiet >"$out/xi_bad.log" 2>&1; then
  echo "FAIL: a continuous model guided a discrete collection"
  exit 1
fi
[[ ! -e "$out/xi_bad/collect_summary.json" && ! -e "$out/xi_bad/demonstrator.json" ]] ||
  { echo "FAIL: a refused guide still collected"; exit 1; }
run table1 table1 "${common[@]}" --tasks 2 --seed 31337 --spaces continuous \
  --model-continuous "$out/ppo/best.model" --rollouts 2 --horizon 2 --out "$out/table1" --quiet
# The ablation view of two runs (here the same run twice: both columns must agree), and a
# malformed log refused naming its file and line.
run ablation train ablation --on "$out/ppo" --off "$out/ppo" --out "$out/ablation"
[[ -s "$out/ablation.png" ]] || { echo "FAIL: no ablation PNG"; exit 1; }
mkdir -p "$out/bad_ppo"
sed '3s/^\([0-9]*\),[^,]*,/\1,x,/' "$out/ppo/ppo.csv" >"$out/bad_ppo/ppo.csv"
if "$rhp" train ablation --on "$out/bad_ppo" --off "$out/ppo" --out "$out/bad" >"$out/bad.log" 2>&1; then
  echo "FAIL: a malformed ppo.csv was accepted"
  exit 1
fi
grep -q "bad_ppo/ppo.csv line 3: 'x' is not a number" "$out/bad.log" ||
  { echo "FAIL: the malformed log's error does not name file and line"; cat "$out/bad.log"; exit 1; }
for f in last.model best.model checkpoint.json ppo.csv ppo.png; do
  [[ -s "$out/ppo/$f" ]] || { echo "FAIL: no $out/ppo/$f"; exit 1; }
done
python3 - "$out/ppo/ppo.csv" "$out/eval.json" "$out/table1/table1.json" "$out/table1/table1.md" \
  "$out/eval_sampled.json" "$out/ablation.csv" \
  <<'PY' || exit 1
import csv, json, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert [int(r["iteration"]) for r in rows] == [0, 1, 2], [r["iteration"] for r in rows]
for r in rows[1:]:
    for key in ["surrogate", "value_loss", "entropy", "kl", "baseline_kl", "baseline_value_after"]:
        assert math.isfinite(float(r[key])), (r["iteration"], key, r[key])
    assert 3 <= int(r["transitions"]) <= 24, r["transitions"]
    assert r["evaluated"] == "1" and 0.0 <= float(r["eval_success_rate"]) <= 1.0, r
e = json.load(open(sys.argv[2]))
assert e["tasks"] == 2 and e["successes"] + e["drops"] + e["timeouts"] == 2, e
# Table I: the paper's columns, four rows of this project's on the same two tasks; the policy
# alone with the learned model equals rhp eval of it (same tasks, seed and sampling).
t = json.load(open(sys.argv[3]))
assert t["paper"]["continuous"]["success_rate"] == 0.97 and t["paper"]["discrete"]["action_efficiency_mean"] == 0.22, t["paper"]
agents = [(r["space"], r["agent"], r["planner"]) for r in t["rows"]]
assert agents == [("continuous", "RHP, learned heuristic", "rhp"), ("continuous", "learned policy alone", "none"),
                  ("continuous", "RHP, scripted heuristic", "rhp"), ("continuous", "scripted policy alone", "none")], agents
for r in t["rows"]:
    s = r["summary"]
    assert s["tasks"] == 2 and s["successes"] + s["drops"] + s["timeouts"] == 2, r
    low, high = s["success_rate_ci95"]
    assert 0.0 <= low <= s["success_rate"] <= high <= 1.0, s["success_rate_ci95"]
assert t["rows"][0]["heuristic"].endswith("best.model") and t["rows"][3]["heuristic"] == "scripted"
sampled = json.load(open(sys.argv[5]))
alone = t["rows"][1]["summary"]
for key in ["successes", "drops", "timeouts", "mean_actions", "action_efficiency_mean"]:
    assert alone[key] == sampled[key], (key, alone[key], sampled[key])
md = open(sys.argv[4]).read()
ablation = list(csv.DictReader(open(sys.argv[6])))
assert [int(r["iteration"]) for r in ablation] == [0, 1, 2], [r["iteration"] for r in ablation]
for r in ablation:
    assert r["heldout_success_on"] == r["heldout_success_off"] != "", r
    if r["iteration"] != "0":
        assert r["rollout_success_on"] == r["rollout_success_off"] != "", r
assert "| Success rate | 95% | 97% |" in md and "RHP, scripted heuristic" in md, md
print("ppo pipeline: held-out success", [r["eval_success_rate"] for r in rows], "eval", e["success_rate"])
PY
echo "ppo pipeline end-to-end: passed"
