#!/usr/bin/env bash
# Rewrites references to the model specification so that they point at the shipped copy,
# docs/model.md, which keeps the specification's section numbers (§1-§13):
#
#   MODEL.md §8          -> docs/model.md §8
#   MODEL.md \u00a710    -> docs/model.md \u00a710   (JSON-escaped §)
#   MODEL.md's, MODEL.md -> docs/model.md's, docs/model.md
#   /any/path/MODEL.md   -> docs/model.md
#
# Usage:
#   tools/cite-model.sh [--check] [PATH...]
#
# With no PATH it walks the whole source tree (every file git tracks, outside target/ and this
# script). --check rewrites nothing: it lists the remaining references and exits 1 if there are
# any, so CI can keep the tree clean. The rewrite is idempotent: docs/model.md is never touched.
set -euo pipefail
cd "$(dirname "$0")/.."

check=0
if [[ "${1:-}" == "--check" ]]; then
  check=1
  shift
fi

if [[ $# -gt 0 ]]; then
  files=("$@")
else
  mapfile -t files < <(git ls-files | grep -v -e '^target/' -e '^tools/cite-model\.sh$')
fi

# A reference: an optional path prefix, then MODEL.md as a word of its own.
pattern='[A-Za-z0-9_.~/-]*(?<![A-Za-z0-9_])MODEL\.md(?![A-Za-z0-9_])'

status=0
for f in "${files[@]}"; do
  [[ -f "$f" ]] || continue
  grep -Iq . "$f" 2>/dev/null || continue # skip binary and empty files
  if ! grep -Pq "$pattern" "$f"; then
    continue
  fi
  if [[ $check -eq 1 ]]; then
    grep -Pn "$pattern" "$f" | sed "s|^|$f:|"
    status=1
  else
    perl -i -pe "s{$pattern}{docs/model.md}g" "$f"
    echo "rewrote $f"
  fi
done
exit $status
