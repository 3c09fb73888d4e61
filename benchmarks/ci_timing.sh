#!/usr/bin/env bash
# Times CI's steps on a fresh clone of this repository's HEAD: the Release build and suite
# (scripts/test.sh, README's test command) and the sanitizer build and suite
# (scripts/test-sanitize.sh), each step separately, with one ccache folder that the runs share.
#   benchmarks/ci_timing.sh CCACHE_DIR [LABEL]
# Run it twice with the same CCACHE_DIR: the first run after `rm -rf CCACHE_DIR` is a cold CI
# (no cache), the second a warm one (a fresh clone on a machine that built this before).
# Packages are taken as installed (scripts/install-deps.sh) and the Slurm tests follow the
# environment as in .ci/run. Prints one line per step and appends them to
# benchmarks/results/ci_timing.log of the clone's origin.
set -euo pipefail
[[ $# -ge 1 ]] || { echo "usage: $0 CCACHE_DIR [LABEL]" >&2; exit 2; }
export CCACHE_DIR=$(realpath -m "$1")
label=${2:-run}
origin=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
clone=$(mktemp -d /tmp/efflow-ci-timing.XXXXXX)
git clone -q "$origin" "$clone/efflow"
cd "$clone/efflow"
commit=$(git rev-parse --short HEAD)
log=$origin/benchmarks/results/ci_timing.log

step() {
  local name=$1
  shift
  local start=$SECONDS
  "$@" > "$clone/$name.log" 2>&1 || { echo "$name failed: $clone/$name.log" >&2; exit 1; }
  local line
  line=$(printf '%s %s %s %-16s %5d s  load %s' "$(date -u +%FT%TZ)" "$commit" "$label" "$name" \
    $((SECONDS - start)) "$(cut -d' ' -f1-3 /proc/loadavg)")
  echo "$line" | tee -a "$log"
}

mkdir -p "$CCACHE_DIR"
ccache -z > /dev/null
step release-build bash scripts/build.sh -DEFFLOW_BUILD_BENCHMARKS=OFF
step release-tests bash scripts/test.sh
step sanitize-all bash scripts/test-sanitize.sh
for name in release-tests sanitize-all; do
  echo "  $name: ctest $(grep -h 'Total Test time' "$clone/$name.log" | tr -s ' ')" | tee -a "$log"
done
echo "ccache: $(ccache -s | grep -iE 'hits|misses' | tr -s ' ' | tr '\n' ' ')" | tee -a "$log"
rm -rf "$clone"
