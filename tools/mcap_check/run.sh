#!/usr/bin/env bash
# Reads an exported session (`rhp session export DIR --mcap FILE`) with Foxglove's own libraries,
# as Foxglove Studio would: @mcap/core's indexed reader (summary, chunk indexes, CRCs validated)
# and, for every omgidl/cdr channel, @foxglove/omgidl-parser and @foxglove/omgidl-serialization
# decoding each message. Prints the first message of each DDS channel and the counts; exits
# non-zero on anything they refuse. Needs node and npm (the packages are installed from the npm
# registry into build/mcap-check the first time).
#   tools/mcap_check/run.sh FILE.mcap
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
(($# == 1)) || { echo "usage: tools/mcap_check/run.sh FILE.mcap" >&2; exit 2; }
file=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
work="$root/build/mcap-check"
mkdir -p "$work"
cp "$root/tools/mcap_check/check.mjs" "$work/check.mjs"
if [[ ! -d "$work/node_modules/@foxglove/omgidl-serialization" ]]; then
  (cd "$work" && { [[ -f package.json ]] || npm init -y >/dev/null; } &&
    npm install --no-audit --no-fund @mcap/core @foxglove/omgidl-parser @foxglove/omgidl-serialization >/dev/null)
fi
cd "$work" && node check.mjs "$file"
