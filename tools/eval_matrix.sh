#!/usr/bin/env bash
# The task-fidelity matrix: the scripted heuristic alone and inside RHP (N = 8, H = 4), in both
# action spaces, on both task profiles, with perturbed and exact execution; each configuration on
# TASKS x REPEATS tasks (disjoint task sets, same seed). Writes one JSON per configuration and a
# Markdown table of them all to OUT (default out/matrix).
#
#   tools/eval_matrix.sh [OUT] [TASKS] [REPEATS] [SEED]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${1:-out/matrix}
tasks=${2:-100}
repeats=${3:-5}
seed=${4:-11}
rhp="$root/build/bin/rhp"
[[ -x "$rhp" ]] || { echo "eval_matrix: build first (tools/run.sh build)" >&2; exit 2; }
mkdir -p "$out"
for profile in hard sparse; do
  for execution in perturbed exact; do
    for space in continuous discrete; do
      for planner in none rhp; do
        name="${profile}-${execution}-${space}-${planner}"
        if [[ -s "$out/$name.json" ]]; then echo "== $name (done)"; continue; fi
        echo "== $name"
        "$rhp" eval --quiet --task-profile "$profile" --execution "$execution" \
          --action-space "$space" --planner "$planner" --tasks "$tasks" --repeats "$repeats" \
          --seed "$seed" --json "$out/$name.json.part" >"$out/$name.txt"
        mv "$out/$name.json.part" "$out/$name.json"
        grep -E "success rate|efficiency|mean actions" "$out/$name.txt" | head -3
      done
    done
  done
done
python3 "$root/tools/matrix_table.py" "$out" >"$out/matrix.md"
echo "eval_matrix: table in $out/matrix.md"
