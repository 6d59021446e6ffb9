#!/usr/bin/env bash
# Golden outputs: every command on every shipped example, hashed after removing timing fields.
#
#   tools/golden/golden.sh record   # (re)write tools/golden/manifest.txt from this tree
#   tools/golden/golden.sh check    # run again and compare with the committed manifest
#   tools/golden/golden.sh run DIR  # only run, keeping the outputs in DIR (to diff two trees)
#
# A behaviour-preserving change must leave the manifest unchanged. The outputs are normalised
# before hashing: the wall-clock fields (`planning_time_s`, `elapsed_s`) are removed from JSON,
# and in report.html and the terminal output the "1.23 s" timings are blanked and the output
# folder's path is replaced by OUT. Everything else,
# every CSV, SVG and JSON byte, must match.
#
# MUDPEN_BIN selects the binary (default: a release build of this tree); GOLDEN_MANIFEST the
# manifest file (default: tools/golden/manifest.txt).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
cd "$root"
mode=${1:-check}
manifest_file=${GOLDEN_MANIFEST:-$here/manifest.txt}
bin=${MUDPEN_BIN:-}
if [ -z "$bin" ]; then
  cargo build --release --quiet --bin mudpen
  bin="$root/target/release/mudpen"
fi

run_all() {
  local o=$1
  rm -rf "$o"; mkdir -p "$o"
  local m="$bin"
  for ex in paper-baseline paper-baseline-calibrated layered-seabed geology-change; do
    "$m" run "examples/$ex.toml" --out "$o/run-$ex" --quiet
  done
  "$m" paper --out "$o/paper" --no-progress > "$o/paper.stdout"
  for w in wreck-box-22m wreck-layered wreck-infeasible; do
    "$m" plan "examples/$w.toml" --out "$o/plan-$w" > "$o/plan-$w.stdout" || test $? -eq 1
    "$m" bore "examples/$w.toml" --schedule "$o/plan-$w/schedule.csv" --out "$o/bore-$w" \
      > "$o/bore-$w.stdout" || test $? -eq 1
  done
  "$m" ensemble examples/ensemble-stage.toml --samples 2000 --seed 7 --no-progress \
    --out "$o/ens" > "$o/ens.stdout"
  for k in 1 2; do
    "$m" ensemble examples/ensemble-stage.toml --samples 2000 --seed 7 --shard "$k/2" \
      --no-progress --out "$o/shard-$k" > /dev/null
  done
  "$m" merge "$o/shard-1" "$o/shard-2" --out "$o/merged" > /dev/null
  "$m" ensemble examples/ensemble-bore.toml --samples 3 --seed 1 --no-progress \
    --out "$o/ens-bore" > "$o/ens-bore.stdout"
  for ex in paper-baseline layered-seabed; do
    "$m" sensitivity "examples/$ex.toml" --out "$o/sens-$ex" > "$o/sens-$ex.stdout"
  done
  "$m" calibrate tools/golden/calibrate-short.toml --threads 2 --no-progress \
    --out "$o/calibrate" > "$o/calibrate.stdout"
}

# Hash every file of DIR after removing timing fields; one "sha256  path" line per file.
manifest() {
  local o=$1
  (cd "$o" && find . -type f | LC_ALL=C sort | while read -r f; do
    case "$f" in
      *.json)
        python3 - "$f" <<'PY' | sha256sum | sed "s|-|$f|"
import json, sys
TIMING = {"planning_time_s", "elapsed_s"}
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if k not in TIMING}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
text = open(sys.argv[1]).read()
try:
    print(json.dumps(strip(json.loads(text)), sort_keys=False))
except ValueError:
    # not JSON (e.g. a JSON-lines manifest): blank the fields line by line
    import re
    print(re.sub(r'"(planning_time_s|elapsed_s)":\s*[-0-9.eE+]+', '"T":0', text))
PY
        ;;
      *.html|*.stdout)
        sed -E "s|$o|OUT|g; s/[0-9]+\.[0-9]+ s\b/T s/g" "$f" | sha256sum | sed "s|-|$f|" ;;
      *) sha256sum "$f" ;;
    esac
  done)
}

case "$mode" in
  record)
    tmp=$(mktemp -d); run_all "$tmp/out"; manifest "$tmp/out" > "$manifest_file"
    echo "recorded $(wc -l < "$manifest_file") files in $manifest_file"; rm -rf "$tmp" ;;
  check)
    tmp=$(mktemp -d); run_all "$tmp/out"; manifest "$tmp/out" > "$tmp/now.txt"
    if diff "$manifest_file" "$tmp/now.txt" > "$tmp/diff.txt"; then
      echo "golden outputs identical ($(wc -l < "$manifest_file") files)"; rm -rf "$tmp"
    else
      echo "golden outputs differ (outputs kept in $tmp/out):"; cat "$tmp/diff.txt"; exit 1
    fi ;;
  run) run_all "${2:?run needs a DIR}" ; manifest "$2" ;;
  *) echo "usage: $0 record|check|run DIR" >&2; exit 2 ;;
esac
