#!/usr/bin/env bash
# Runs `rhp rt-bench` at 250 Hz and 1 kHz, one after the other (never concurrently: each run loads
# every core itself), and prints the headline figures from the JSON files.
#   tools/rt_bench.sh [SECONDS] [OUT_DIR]      defaults: 60 s, out/rt_bench
# Environment: RHP_BIN (default build/bin/rhp).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
seconds=${1:-60}
out=${2:-$root/out/rt_bench}
rhp=${RHP_BIN:-$root/build/bin/rhp}
mkdir -p "$out"
for rate in 250 1000; do
  echo "== rt-bench ${rate} Hz, ${seconds} s"
  "$rhp" rt-bench --rate "$rate" --seconds "$seconds" --json "$out/rt_bench_${rate}.json" \
    2> "$out/rt_bench_${rate}.log"
done
python3 - "$out" <<'PY'
import json, sys, pathlib
for f in sorted(pathlib.Path(sys.argv[1]).glob("rt_bench_*.json")):
    j = json.loads(f.read_text())
    print(f"{j['rate_hz']:6.0f} Hz: loop p99 {j['loop_p99_us']:.0f} us vs cyclictest p99 "
          f"{j['cyclictest_p99_us']:.0f} us -> ratio {j['ratio_p99']:.2f}; overruns {j['overruns']} "
          f"({j['periods_skipped']} periods skipped) in {j['cycles']} cycles; "
          f"bus load {100*j['bus_load_share']:.0f}% ({'ok' if j['bus_load_ok'] else 'over the limit'})")
PY
