#!/usr/bin/env bash
# The learned heuristic from nothing: for each action space, RRT demonstrations (rhp collect),
# imitation learning (rhp train il) and PPO with the baseline update (rhp train ppo), then the
# shipped model copied to heuristic/models/<space>.model. Every stage is resumable: run the same
# command again after an interruption and finished stages are skipped, the others continue from
# their checkpoints. Each stage's wall time and peak resident memory are appended to
# OUT/stage_times.csv (a resumed stage has one row per run).
#
#   tools/train_models.sh [--out DIR] [--space continuous|discrete|both] [--no-install]
#
# Environment (the defaults are the shipped models' settings):
#   RHP_BIN                    the rhp binary (default build/bin/rhp)
#   RHP_TRAIN_THREADS          threads per stage (default 0: one per core)
#   RHP_COLLECT_TASKS_C/_D     demonstration tasks (default 1200 continuous, 600 discrete)
#   RHP_PPO_ITERATIONS_C/_D    PPO iterations (default 150 continuous, 45 discrete)
#
# The shipped model is PPO's best.model: the iteration of highest held-out success of the sampled
# policy (ppo: eval_every, eval_tasks of config/training_default_models.yaml; eval_task_seed's
# tasks are never trained on).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=out/models
spaces=(continuous discrete)
install=1
while (($#)); do
  case $1 in
    --out) out=$2; shift 2 ;;
    --space)
      case $2 in
        both) spaces=(continuous discrete) ;;
        continuous | discrete) spaces=("$2") ;;
        *) echo "train_models: --space must be continuous, discrete or both, not '$2'" >&2; exit 2 ;;
      esac
      shift 2 ;;
    --no-install) install=0; shift ;;
    *) echo "train_models: unknown argument '$1' (see the header of $0)" >&2; exit 2 ;;
  esac
done
rhp=${RHP_BIN:-$root/build/bin/rhp}
[[ -x "$rhp" ]] || { echo "train_models: $rhp is not built (tools/run.sh build)" >&2; exit 2; }
threads=${RHP_TRAIN_THREADS:-0}
training_config="$root/config/training_default_models.yaml"
mkdir -p "$out"
times="$out/stage_times.csv"
[[ -s "$times" ]] || echo "space,stage,wall_s,peak_rss_mib,exit_code" >"$times"

run_stage() {  # <space> <stage> <done marker: skip if present, touched on success> <command...>
  local space=$1 stage=$2 marker=$3
  shift 3
  if [[ -e "$marker" ]]; then
    echo "== $space $stage: done before ($marker)"
    return 0
  fi
  echo "== $space $stage: $*"
  local start end rc=0 rss_kib=0 rss_file="$out/.$space.$stage.rss"
  start=$(date +%s.%N)
  if [[ -x /usr/bin/time ]]; then  # GNU time: the peak resident set of the stage's processes
    /usr/bin/time -f "%M" -o "$rss_file" "$@" || rc=$?
    rss_kib=$(tail -n1 "$rss_file" 2>/dev/null || echo 0)
    [[ $rss_kib =~ ^[0-9]+$ ]] || rss_kib=0
  else
    "$@" || rc=$?
  fi
  end=$(date +%s.%N)
  awk -v s="$space" -v g="$stage" -v a="$start" -v b="$end" -v k="$rss_kib" -v c="$rc" \
    'BEGIN { printf "%s,%s,%.1f,%.0f,%d\n", s, g, b - a, k / 1024, c }' >>"$times"
  if ((rc != 0)); then
    echo "train_models: $space $stage failed (exit $rc); rerun the same command to resume" >&2
    exit "$rc"
  fi
  touch "$marker"
}

for space in "${spaces[@]}"; do
  if [[ $space == continuous ]]; then
    tasks=${RHP_COLLECT_TASKS_C:-1200} seed=1000 iterations=${RHP_PPO_ITERATIONS_C:-150}
  else
    tasks=${RHP_COLLECT_TASKS_D:-600} seed=2000 iterations=${RHP_PPO_ITERATIONS_D:-45}
  fi
  dir="$out/$space"
  mkdir -p "$dir"
  run_stage "$space" collect "$dir/demos/collect_summary.json" \
    "$rhp" collect --action-space "$space" --tasks "$tasks" --seed "$seed" --threads "$threads" \
    --training-config "$training_config" --out "$dir/demos"
  run_stage "$space" il "$dir/il.model.done" \
    "$rhp" train il --demos "$dir/demos" --action-space "$space" --out "$dir/il.model" \
    --training-config "$training_config" --threads "$threads" --resume
  run_stage "$space" ppo "$dir/ppo.done" \
    "$rhp" train ppo --init "$dir/il.model" --out "$dir/ppo" --iterations "$iterations" \
    --training-config "$training_config" --threads "$threads" --resume
  if ((install)); then
    mkdir -p "$root/heuristic/models"
    cp "$dir/ppo/best.model" "$root/heuristic/models/$space.model"
    echo "== $space: installed heuristic/models/$space.model (PPO's best held-out iteration)"
  fi
done
echo "train_models: stage times in $times"
cat "$times"
