#!/usr/bin/env bash
# Runs efflow's libFuzzer targets (tests/fuzz/README.md).
#   scripts/fuzz.sh SECONDS [TARGET...]
# TARGET: config override robomimic checkpoint bundle sweep manifest metrics eval_json (default:
# all).
# Configures and builds build-fuzz/ (clang, ASan + UBSan, libFuzzer) when needed, building only
# the fuzz targets, then runs each target for SECONDS on a copy of its seed corpus in a work
# folder (tests/fuzz/corpus is never written) and prints executions, coverage and any crash.
# Environment: CC/CXX (default clang-16/clang++-16, else clang/clang++), FUZZ_BUILD_DIR
# (build-fuzz), FUZZ_WORK_DIR (a new folder under /tmp), FUZZ_JOBS (ninja -j, default 2),
# FUZZ_ARGS (extra libFuzzer flags).
set -euo pipefail

usage() {
  echo "usage: $0 SECONDS [config|override|robomimic|checkpoint|bundle|sweep|manifest|metrics|eval_json ...]" >&2
  exit 2
}
[[ $# -ge 1 && $1 =~ ^[0-9]+$ ]] || usage
seconds=$1
shift
all_targets=(config override robomimic checkpoint bundle sweep manifest metrics eval_json)
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=("${all_targets[@]}")
for t in "${targets[@]}"; do
  [[ " ${all_targets[*]} " == *" $t "* ]] || { echo "unknown target '$t'" >&2; usage; }
done

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${FUZZ_BUILD_DIR:-$root/build-fuzz}
work=${FUZZ_WORK_DIR:-$(mktemp -d /tmp/efflow-fuzz.XXXXXX)}
mkdir -p "$work"

if [[ -z ${CC:-} || -z ${CXX:-} ]]; then
  if command -v clang++-16 >/dev/null; then CC=clang-16 CXX=clang++-16; else CC=clang CXX=clang++; fi
fi
sanitize="-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined"
if [[ ! -f $build/build.ninja ]]; then
  CC=$CC CXX=$CXX nice cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DEFFLOW_FUZZ=ON -DEFFLOW_BUILD_TESTS=OFF -DEFFLOW_BUILD_BENCHMARKS=OFF \
    "-DCMAKE_C_FLAGS=$sanitize" "-DCMAKE_CXX_FLAGS=$sanitize" \
    -DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined \
    -DCMAKE_SHARED_LINKER_FLAGS=-fsanitize=address,undefined
fi
nice ninja -C "$build" -j "${FUZZ_JOBS:-2}" "${targets[@]/#/fuzz_}"

# ASan: leaks are findings; UBSan: stop with a stack at the first report.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

status=0
printf '\n%-11s %12s %8s %8s  %s\n' target executions cov ft result
summary=()
for t in "${targets[@]}"; do
  corpus=$work/$t/corpus
  artifacts=$work/$t/artifacts/
  mkdir -p "$corpus" "$artifacts"
  cp -n "$root/tests/fuzz/corpus/$t/"* "$corpus/" 2>/dev/null || true
  log=$work/$t/fuzz.log
  rc=0
  # The readers read each file in a child process first (core/tensor/child_process.h); the
  # child inherits libFuzzer's malloc hook, which would dump an "oom-" artifact for a single
  # allocation above -malloc_limit_mb (default: the RSS limit) that HDF5 asks for there, on a
  # file the parent then refuses. So the limit on one allocation is 64 GiB: such a request
  # in the parent still fails (ASan, allocator_may_return_null) or grows the RSS past 4 GiB.
  (cd "$work/$t" && nice "$build/tests/fuzz/fuzz_$t" -max_total_time="$seconds" \
     -artifact_prefix="$artifacts" -print_final_stats=1 -rss_limit_mb=4096 \
     -malloc_limit_mb=65536 -timeout=30 \
     ${FUZZ_ARGS:-} "$corpus") >"$log" 2>&1 || rc=$?
  # Without -fork the final stats count the executions; with -fork=N the last "#N:" status
  # line does (a grep that finds nothing must not end the script: set -e, pipefail).
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1 || true)
  if [[ -z $execs ]]; then
    execs=$(grep -Eo '^#[0-9]+' "$log" | tail -1 | tr -d '#' || true)
  fi
  cov=$(grep -Eo 'cov: [0-9]+' "$log" | tail -1 | grep -Eo '[0-9]+' || true)
  ft=$(grep -Eo 'ft: [0-9]+' "$log" | tail -1 | grep -Eo '[0-9]+' || true)
  # -fork=N with -ignore_crashes=1 keeps going past findings; its status lines count them.
  crashes=$(grep -Eo 'oom/timeout/crash: [0-9/]+' "$log" | tail -1 | cut -d' ' -f2 || true)
  found=$(find "$artifacts" -type f | sort)
  if [[ -n $found ]]; then
    result="FOUND $(echo "$found" | wc -l) artifacts${crashes:+ (oom/timeout/crash $crashes)}: $artifacts (log: $log)"
    status=1
  elif [[ $rc -ne 0 ]]; then
    result="exit $rc without an artifact (log: $log)"
    status=1
  else
    result="no crash (corpus: $corpus)"
  fi
  summary+=("$(printf '%-11s %12s %8s %8s  %s' "$t" "${execs:-?}" "${cov:-?}" "${ft:-?}" "$result")")
  echo "${summary[-1]}"
done
echo
echo "work folder: $work"
echo "reproduce a finding: $build/tests/fuzz/fuzz_TARGET ARTIFACT"
exit $status
