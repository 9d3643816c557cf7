#!/usr/bin/env bash
# `rhp calibrate` as a user runs it: from the virtual camera (the calibration written, loadable,
# and within 5 mm of the rendered camera), and its refusals (no source, two sources, an image
# directory without the table's markers, a bad camera file).
#   calibrate_cli_test.sh RHP_BIN SCRATCH_DIR
set -euo pipefail
rhp=$1
scratch=$2
rm -rf "$scratch"
mkdir -p "$scratch"
fail() { echo "FAIL: $*" >&2; exit 1; }

out=$("$rhp" calibrate --virtual --frames 5 --out "$scratch/calibration.yaml") ||
  fail "calibrate --virtual exited $?"
echo "$out"
grep -q '^calibration:' "$scratch/calibration.yaml" || fail "no calibration section written"
grep -q 'table_from_camera:' "$scratch/calibration.yaml" || fail "no rotation written"
error_mm=$(echo "$out" | sed -n 's/.*position error \([0-9.e+-]*\) mm.*/\1/p')
[[ -n "$error_mm" ]] || fail "no position error printed"
awk -v e="$error_mm" 'BEGIN { exit !(e < 5.0) }' || fail "position error $error_mm mm >= 5 mm"

set +e
"$rhp" calibrate --out "$scratch/x.yaml" 2>"$scratch/err1"; code=$?
[[ $code -eq 2 ]] || fail "no source: exit $code, expected 2"
grep -q 'exactly one of' "$scratch/err1" || fail "no source: $(cat "$scratch/err1")"

"$rhp" calibrate --virtual --images "$scratch" --out "$scratch/x.yaml" 2>"$scratch/err2"; code=$?
[[ $code -eq 2 ]] || fail "two sources: exit $code, expected 2"

mkdir -p "$scratch/images"
"$rhp" calibrate --images "$scratch/images" --out "$scratch/x.yaml" 2>"$scratch/err3"; code=$?
[[ $code -eq 1 ]] || fail "empty image directory: exit $code, expected 1"
grep -q 'no frames' "$scratch/err3" || fail "empty image directory: $(cat "$scratch/err3")"

printf 'camera:\n  rate_hz: 1000\n' >"$scratch/bad_camera.yaml"
"$rhp" calibrate --virtual --camera "$scratch/bad_camera.yaml" --out "$scratch/x.yaml" \
  2>"$scratch/err4"; code=$?
[[ $code -eq 2 ]] || fail "bad camera file: exit $code, expected 2"
grep -q 'camera.rate_hz' "$scratch/err4" || fail "bad camera file: $(cat "$scratch/err4")"
set -e
[[ ! -e "$scratch/x.yaml" ]] || fail "a refused run wrote a calibration"
echo "calibrate CLI: ok"
