#!/usr/bin/env bash
# `mpirun -np 2 rhp eval|collect|train ppo|table1` against one process on the same seeds, on one machine:
# the same figures (decision and wall times aside), the same per-episode CSV, demonstration shards
# equal byte for byte but their planning times, the same collection summary, resuming across
# ranks, the same PPO training log and policy; a bad option and a rank that fails alone end the
# job promptly with a non-zero exit instead of hanging it.
#   mpi_test.sh <rhp binary> <scratch dir>
set -euo pipefail
rhp=$1
out=$2
rm -rf "$out"
mkdir -p "$out"

# Two ranks on however many cores (--oversubscribe); shared memory without the kernel's
# cross-process copy, which containers often forbid; as root, OpenMPI needs explicit consent.
mpirun_args=(--oversubscribe --mca btl self,vader --mca btl_vader_single_copy_mechanism none)
if [[ $(id -u) -eq 0 ]]; then mpirun_args+=(--allow-run-as-root); fi
two_ranks() { timeout 180 mpirun "${mpirun_args[@]}" -np 2 "$rhp" "$@"; }
one_process() { timeout 180 "$rhp" "$@"; }

failures=0
fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}

# Every figure of two eval summaries but the times must be equal.
same_eval() {  # <one.json> <two.json>
  python3 - "$1" "$2" <<'PY'
import json, sys
one, two = (json.load(open(p)) for p in sys.argv[1:3])
for s in (one, two):
    for timed in ("wall_s", "decision_ms_p50", "decision_ms_p95"):
        s.pop(timed)
assert one == two, f"summaries differ:\n one process {one}\n two ranks   {two}"
print(f"  equal: {one['tasks']} tasks, {one['successes']} successes, {one['drops']} drops, "
      f"{one['timeouts']} timeouts, mean actions {one['mean_actions']}, "
      f"efficiency {one['action_efficiency_mean']}")
PY
}

eval_case() {  # <name> <eval options...>
  local name=$1
  shift
  local start=$SECONDS
  one_process eval "$@" --quiet --json "$out/$name.one.json" --csv "$out/$name.one.csv" \
    >"$out/$name.one.log" 2>&1 || { fail "$name: one process exited $?"; return; }
  local one_s=$((SECONDS - start))
  start=$SECONDS
  two_ranks eval "$@" --quiet --json "$out/$name.two.json" --csv "$out/$name.two.csv" \
    >"$out/$name.two.log" 2>&1 || { fail "$name: two ranks exited $?"; cat "$out/$name.two.log"; return; }
  echo "$name: one process ${one_s} s, two ranks $((SECONDS - start)) s"
  same_eval "$out/$name.one.json" "$out/$name.two.json" || fail "$name: summaries differ"
  cmp "$out/$name.one.csv" "$out/$name.two.csv" || fail "$name: per-episode CSVs differ"
  # Only rank 0 prints the summary.
  [[ $(grep -c "wall time" "$out/$name.two.log") -eq 1 ]] ||
    fail "$name: expected one summary in the two ranks' output"
}

eval_case policy --tasks 6 --seed 5 --threads 1 --planner none
# Successes and timeouts mixed, over two repeats (12 episodes): the repeats' spread too.
eval_case discrete --tasks 6 --seed 3 --repeats 2 --threads 1 --planner none --action-space discrete
eval_case rhp --tasks 4 --seed 7 --threads 1 --planner rhp --rollouts 8 --horizon 3 \
  --planner-threads 1

# Collection: the same shards byte for byte, the same summary (times aside), then a resumed run
# over both ranks skips what is there.
collect_args=(collect --tasks 6 --shard-size 2 --seed 3 --threads 1 --max-expansions 300
  --time-limit-s 600 --quiet)
one_process "${collect_args[@]}" --out "$out/collect_one" >"$out/collect_one.log" 2>&1 ||
  fail "collect: one process exited $?"
two_ranks "${collect_args[@]}" --out "$out/collect_two" >"$out/collect_two.log" 2>&1 ||
  { fail "collect: two ranks exited $?"; cat "$out/collect_two.log"; }
shards_one=$(cd "$out/collect_one" && ls ./*.rhpdemo) || true
shards_two=$(cd "$out/collect_two" && ls ./*.rhpdemo) || true
[[ "$shards_one" == "$shards_two" && $(wc -l <<<"$shards_one") -eq 3 ]] ||
  fail "collect: shard files differ: '$shards_one' against '$shards_two'"
# Byte for byte but the RRT's wall time per task (payload bytes 17..24 of each record, a time like
# the summary's) and the record checksum over it: two one-process runs differ there too.
same_shard() {  # <one.rhpdemo> <two.rhpdemo>
  python3 - "$1" "$2" <<'PY'
import struct, sys
def timeless(path):
    data = open(path, "rb").read()
    (count,) = struct.unpack_from("<I", data, 20)
    parts, offset = [data[:32]], 32
    for _ in range(count):
        magic, index, length, _checksum = struct.unpack_from("<IIQQ", data, offset)
        offset += 24
        payload = bytearray(data[offset:offset + length])
        offset += length
        payload[17:25] = bytes(8)  # f64 planning wall time
        parts.append((magic, index, bytes(payload)))
    assert offset == len(data), f"{path}: {len(data) - offset} bytes after the records"
    return parts
one, two = timeless(sys.argv[1]), timeless(sys.argv[2])
assert one == two, f"{sys.argv[1]} and {sys.argv[2]} differ beyond the planning times"
PY
}
for shard in $shards_one; do
  same_shard "$out/collect_one/$shard" "$out/collect_two/$shard" || fail "collect: $shard differs"
done
same_collect() {  # <one summary> <two summary>
  python3 - "$1" "$2" <<'PY'
import json, sys
one, two = (json.load(open(p)) for p in sys.argv[1:3])
for key in ("tasks", "solved", "solve_rate", "median_demo_steps", "mean_demo_steps",
            "demo_steps_total", "median_expansions", "tasks_this_run", "skipped", "failed_tasks"):
    assert one[key] == two[key], f"{key}: one process {one[key]}, two ranks {two[key]}"
print(f"  equal: {one['solved']} of {one['tasks']} solved, {one['demo_steps_total']} steps")
PY
}
same_collect "$out/collect_one/collect_summary.json" "$out/collect_two/collect_summary.json" ||
  fail "collect: summaries differ"
[[ $(grep -c "solved" "$out/collect_two.log") -eq 1 ]] ||
  fail "collect: expected one summary in the two ranks' output"
two_ranks "${collect_args[@]}" --out "$out/collect_two" >"$out/collect_resumed.log" 2>&1 ||
  fail "collect: resumed two ranks exited $?"
python3 - "$out/collect_one/collect_summary.json" "$out/collect_two/collect_summary.json" <<'PY' ||
import json, sys
one, resumed = (json.load(open(p)) for p in sys.argv[1:3])
assert resumed["skipped"] == 6 and resumed["tasks_this_run"] == 0, resumed
assert resumed["solved"] == one["solved"] and resumed["tasks"] == one["tasks"], resumed
PY
  fail "collect: the resumed run did not skip every task"

# PPO: the ranks share each iteration's roll-outs, rank 0 optimises. On a tiny task set (lone
# targets, 8 actions) from a small imitation model: the same training log (times aside) and the
# same resulting policy as one process.
cat >"$out/sim.yaml" <<'YAML'
task:
  min_clutter: 0
  max_clutter: 0
reward:
  max_actions: 8
YAML
cat >"$out/training.yaml" <<'YAML'
imitation:
  epochs: 2
  batch: 16
  validation_share: 0.0
ppo:
  episodes_per_iteration: 5
  epochs: 2
  batch: 8
  baseline_epochs: 1
  eval_tasks: 2
YAML
tiny=(--config "$out/sim.yaml")
one_process collect "${tiny[@]}" --tasks 3 --seed 5 --max-expansions 400 --out "$out/ppo_demos" \
  --quiet >"$out/ppo_collect.log" 2>&1 || fail "ppo: collect exited $?"
one_process train il "${tiny[@]}" --training-config "$out/training.yaml" --demos "$out/ppo_demos" \
  --out "$out/il.model" --quiet >"$out/il.log" 2>&1 || fail "ppo: train il exited $?"
ppo_args=(train ppo "${tiny[@]}" --training-config "$out/training.yaml" --init "$out/il.model"
  --quiet)
one_process "${ppo_args[@]}" --out "$out/ppo_one" --iterations 2 >"$out/ppo_one.log" 2>&1 ||
  fail "ppo: one process exited $?"
two_ranks "${ppo_args[@]}" --out "$out/ppo_two" --iterations 2 >"$out/ppo_two.log" 2>&1 ||
  { fail "ppo: two ranks exited $?"; cat "$out/ppo_two.log"; }
# Resumed to a third iteration, each the way it started.
one_process "${ppo_args[@]}" --out "$out/ppo_one" --iterations 3 --resume \
  >"$out/ppo_one_resumed.log" 2>&1 || fail "ppo: resumed one process exited $?"
two_ranks "${ppo_args[@]}" --out "$out/ppo_two" --iterations 3 --resume \
  >"$out/ppo_two_resumed.log" 2>&1 || fail "ppo: resumed two ranks exited $?"
python3 - "$out/ppo_one/ppo.csv" "$out/ppo_two/ppo.csv" <<'PY' || fail "ppo: training logs differ"
import csv, sys
timed = {"rollout_s", "optimise_s", "eval_s", "seconds"}
one, two = ([{k: v for k, v in r.items() if k not in timed} for r in csv.DictReader(open(p))]
            for p in sys.argv[1:3])
assert [r["iteration"] for r in one] == ["0", "1", "2", "3"], one
assert one == two, f"one process {one}\ntwo ranks   {two}"
print(f"  equal: {len(one) - 1} iterations, {one[-1]['transitions']} transitions in the last, "
      f"surrogate {one[-1]['surrogate']}, KL {one[-1]['kl']}")
PY
for model in one two; do
  one_process eval "${tiny[@]}" --tasks 3 --seed 31337 --threads 1 --planner none \
    --heuristic "$out/ppo_$model/last.model" --quiet --csv "$out/ppo_$model.csv" \
    >"$out/ppo_eval_$model.log" 2>&1 || fail "ppo: eval of the $model model exited $?"
done
cmp "$out/ppo_one.csv" "$out/ppo_two.csv" || fail "ppo: the trained policies act differently"
[[ $(grep -c "train ppo:" "$out/ppo_two.log") -eq 1 ]] ||
  fail "ppo: expected one report in the two ranks' output"
grep -q "(resumed)" "$out/ppo_two_resumed.log" || fail "ppo: the two ranks did not resume"

# Table I over two ranks: every row the same figures as one process (the shipped continuous
# model; 3 tasks, a small search), one table written, by rank 0.
table1_args=(table1 --tasks 3 --seed 9 --spaces continuous --threads 1 --rollouts 2 --horizon 2 --quiet)
one_process "${table1_args[@]}" --out "$out/table1_one" >"$out/table1_one.log" 2>&1 ||
  fail "table1: one process exited $?"
two_ranks "${table1_args[@]}" --out "$out/table1_two" >"$out/table1_two.log" 2>&1 ||
  { fail "table1: two ranks exited $?"; cat "$out/table1_two.log"; }
python3 - "$out/table1_one/table1.json" "$out/table1_two/table1.json" <<'PY' || fail "table1: rows differ"
import json, sys
one, two = (json.load(open(p)) for p in sys.argv[1:3])
assert len(one["rows"]) == len(two["rows"]) == 4, (len(one["rows"]), len(two["rows"]))
for a, b in zip(one["rows"], two["rows"]):
    for r in (a, b):
        for timed in ("wall_s", "decision_ms_p50", "decision_ms_p95"):
            r["summary"].pop(timed)
    assert a == b, f"row differs:\n one process {a}\n two ranks   {b}"
print("  table1: 4 rows equal,", [r["summary"]["successes"] for r in one["rows"]], "successes")
PY
[[ $(grep -c "^table1: " "$out/table1_two.log") -eq 1 ]] || fail "table1: expected one report from two ranks"

# A bad option on every rank: a message and a non-zero exit, within seconds.
start=$SECONDS
if two_ranks eval --tasks 2 --no-such-option >"$out/bad_option.log" 2>&1; then
  fail "a bad option under mpirun exited 0"
fi
grep -q "no-such-option" "$out/bad_option.log" || fail "no message about the bad option"
((SECONDS - start < 30)) || fail "a bad option took $((SECONDS - start)) s to end the job"

# Rank 1 alone fails (its first episode's video cannot be written, a directory is in the way)
# while rank 0 waits for its records: the job must end with rank 1's message, not hang.
mkdir -p "$out/videos/episode_1.avi"
start=$SECONDS
if two_ranks eval --tasks 4 --seed 1 --threads 1 --planner none --quiet --video "$out/videos" \
  >"$out/failing_rank.log" 2>&1; then
  fail "a failing rank under mpirun exited 0"
fi
grep -q "rank 1 of 2" "$out/failing_rank.log" || fail "no message naming the failing rank"
((SECONDS - start < 60)) || fail "a failing rank took $((SECONDS - start)) s to end the job"

if ((failures > 0)); then
  echo "$failures failure(s); logs in $out"
  exit 1
fi
echo "mpi end to end: all passed"
