#!/usr/bin/env bash
# Runs fuzz inputs (artifacts or corpus files of the HDF5 targets) through the real efflow CLI,
# once reading in-process (EFFLOW_IN_PROCESS_READS=1) and once as efflow reads by default (a
# child process first), and counts the exit codes of each: 2 with one line on stderr is a refusal
# as promised, 139 a segfault, 124 a hang past 60 s (tests/fuzz/README.md, "Findings").
#   scripts/fuzz-cli-check.sh checkpoint FILE...   each FILE as final.h5 of a 1-step toy run: efflow eval
#   scripts/fuzz-cli-check.sh dataset FILE...      efflow replay FILE --demo 0
# Environment: EFFLOW (default build/apps/efflow).
set -uo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
efflow=${EFFLOW:-$root/build/apps/efflow}
kind=${1:-}
[[ $kind == checkpoint || $kind == dataset ]] || {
  echo "usage: $0 checkpoint|dataset FILE..." >&2
  exit 2
}
shift
work=$(mktemp -d /tmp/efflow-fuzz-cli.XXXXXX)
trap 'rm -rf "$work"' EXIT
if [[ $kind == checkpoint ]]; then
  "$efflow" train "$root/configs/experiments/toy_cfm.yaml" train.steps=1 \
    'policy.velocity_field.hidden_dims=[8]' policy.velocity_field.time_embed_dim=4 \
    --out "$work/run" >/dev/null 2>&1 || { echo "cannot train the toy run" >&2; exit 1; }
fi

declare -A counts
files=0
for file in "$@"; do
  [[ -f $file ]] || continue
  files=$((files + 1))
  for in_process in 1 0; do
    if [[ $kind == checkpoint ]]; then
      cp "$file" "$work/run/checkpoints/final.h5"
      rm -f "$work/run/eval.json"
      EFFLOW_IN_PROCESS_READS=$in_process timeout 60 "$efflow" eval "$work/run" \
        --checkpoint final --nfe 1 >/dev/null 2>"$work/stderr"
    else
      cp "$file" "$work/data.hdf5"
      EFFLOW_IN_PROCESS_READS=$in_process timeout 60 "$efflow" replay "$work/data.hdf5" \
        --demo 0 >/dev/null 2>"$work/stderr"
    fi
    rc=$?
    key="$( ((in_process)) && echo in-process || echo child-first) exit $rc"
    lines=$(wc -l <"$work/stderr")
    [[ $rc == 2 && $lines != 1 ]] && key="$key ($lines lines on stderr)"
    counts[$key]=$((${counts[$key]:-0} + 1))
  done
done 2>/dev/null # bash's own "Segmentation fault" lines
echo "$kind: $files files"
for key in "${!counts[@]}"; do echo "  $key: ${counts[$key]}"; done | sort
