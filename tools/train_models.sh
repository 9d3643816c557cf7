#!/usr/bin/env bash
# The learned heuristic from nothing, for each action space, by the project's own commands
# (demonstrations, imitation learning, PPO with the baseline update and, in the continuous space,
# two rounds of expert iteration), then the shipped model copied to
# heuristic/models/<space>.model. Every stage is resumable: run the same command again after an
# interruption and finished stages are skipped, the others continue where they stopped. Each
# stage's wall time and peak resident memory are appended to OUT/stage_times.csv (a resumed stage
# has one row per run).
#
#   tools/train_models.sh [--out DIR] [--space continuous|discrete|both] [--no-install]
#
# Environment:
#   RHP_BIN              the rhp binary (default build/bin/rhp)
#   RHP_TRAIN_THREADS    threads per stage (default 0: one per core; the shipped models: 1)
#   RHP_TASKS_DIVISOR    divides every stage's task count (default 1). A quick trial of the whole
#                        continuous script: RHP_TASKS_DIVISOR=20 RHP_PPO_ITERATIONS=2, about 3 min
#                        on 2 cores (with 100 its guides are too weak: a teacher may solve nothing,
#                        and imitation refuses a set without a success)
#   RHP_PPO_ITERATIONS   PPO iterations of the continuous space (default 40)
#
# Continuous (README "The shipped models and Table I"):
#   teacher   1500 tasks of seed 3000: RHP (N 16, H 4) guided by the scripted heuristic, planning
#             from the exact state            -> teacher/
#   il        imitation of teacher/'s successes -> il.model
#   ppo       40 PPO iterations from il.model  -> ppo/best.model (held-out best: an efficient guide)
#   xi        1000 tasks of seed 3200: RHP (N 16, H 4) guided by ppo/best.model, planning from
#             observations as the robot does  -> xi/
#   xi_il     imitation of xi/'s successes     -> xi.model
#   xi2       600 tasks of seed 3300: RHP (N 16, H 4) guided by xi.model, from observations
#                                              -> xi2/
#   xi2_il    imitation of xi/ and xi2/, their failed episodes training the value head only
#                                              -> xi2.model, the shipped model
# Every teacher keeps its failed episodes (rhp collect --failed-episodes keep); only the last
# imitation uses them (--failed-value-weight: 0 leaves them out): that is how the shipped model was
# made, and what it was measured as (README).
# Discrete: 600 tasks of seed 2000 solved by the kinodynamic RRT (rhp collect), imitation of them,
# 45 PPO iterations of 64 episodes on tasks of seed 1001; the shipped model is PPO's best.model (its
# best held-out iteration). RHP demonstrations (guided by the scripted heuristic, H 4 and 8, up to
# 3000 tasks) gave a discrete policy that did no better inside RHP.
# In the continuous space imitating the RRT's paths gave a policy that RHP could not use well.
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

divisor=${RHP_TASKS_DIVISOR:-1}
[[ $divisor =~ ^[1-9][0-9]*$ ]] || { echo "train_models: RHP_TASKS_DIVISOR must be a positive integer, not '$divisor'" >&2; exit 2; }
ppo_iterations=${RHP_PPO_ITERATIONS:-40}
[[ $ppo_iterations =~ ^[1-9][0-9]*$ ]] || { echo "train_models: RHP_PPO_ITERATIONS must be a positive integer, not '$ppo_iterations'" >&2; exit 2; }

collect_rhp() {  # <space> <stage> <dir> <seed> <tasks> <extra collect arguments...>
  local space=$1 stage=$2 demos=$3 seed=$4 tasks=$(( ($5 + divisor - 1) / divisor ))
  shift 5
  run_stage "$space" "$stage" "$demos/.done" \
    "$rhp" collect --demonstrator rhp --action-space "$space" --tasks "$tasks" --seed "$seed" \
    --threads "$threads" --out "$demos" --quiet "$@"
}

imitate() {  # <space> <stage> <model> <demonstration directories...> [train il options...]
  local space=$1 stage=$2 model=$3
  shift 3
  local dirs=() options=()
  while (($#)) && [[ $1 != --* ]]; do dirs+=("$1"); shift; done
  options=("$@")
  run_stage "$space" "$stage" "$model.done" \
    "$rhp" train il --demos "${dirs[@]}" --action-space "$space" --out "$model" \
    --training-config "$training_config" --threads "$threads" --resume --quiet "${options[@]}"
}

for space in "${spaces[@]}"; do
  dir="$out/$space"
  mkdir -p "$dir"
  if [[ $space == continuous ]]; then
    collect_rhp "$space" teacher "$dir/teacher" 3000 1500 --teacher-view exact
    imitate "$space" il "$dir/il.model" "$dir/teacher" --failed-value-weight 0
    run_stage "$space" ppo "$dir/ppo.done" \
      "$rhp" train ppo --init "$dir/il.model" --out "$dir/ppo" --iterations "$ppo_iterations" \
      --training-config "$training_config" --threads "$threads" --resume --quiet
    collect_rhp "$space" xi "$dir/xi" 3200 1000 --heuristic "$dir/ppo/best.model" \
      --teacher-view observed
    imitate "$space" xi_il "$dir/xi.model" "$dir/xi" --failed-value-weight 0
    collect_rhp "$space" xi2 "$dir/xi2" 3300 600 --heuristic "$dir/xi.model" --teacher-view observed
    imitate "$space" xi2_il "$dir/xi2.model" "$dir/xi" "$dir/xi2"
    shipped="$dir/xi2.model"
  else
    run_stage "$space" collect "$dir/demos/collect_summary.json" \
      "$rhp" collect --action-space "$space" --tasks "$(( (600 + divisor - 1) / divisor ))" \
      --seed 2000 --threads "$threads" --training-config "$training_config" --out "$dir/demos"
    imitate "$space" il "$dir/il.model" "$dir/demos"
    run_stage "$space" ppo "$dir/ppo.done" \
      "$rhp" train ppo --init "$dir/il.model" --out "$dir/ppo" --iterations 45 \
      --training-config "$training_config" --threads "$threads" --resume --quiet
    shipped="$dir/ppo/best.model"
  fi
  if ((install)); then
    mkdir -p "$root/heuristic/models"
    cp "$shipped" "$root/heuristic/models/$space.model"
    echo "== $space: installed heuristic/models/$space.model ($shipped)"
  fi
done
echo "train_models: stage times in $times"
cat "$times"
