#!/usr/bin/env bash
# Builds efflow (without the benchmarks, which no test runs: scripts/build.sh builds them) and
# runs the whole test suite (GoogleTest through CTest). Extra arguments go to ctest, e.g.
#   scripts/test.sh -L unit        the in-process tests only (labels: tests/CMakeLists.txt)
#   scripts/test.sh -LE slow       all but the slowest
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh -DEFFLOW_BUILD_BENCHMARKS=OFF
# Tests run two programs at a time on two cores, one thread each (the tests that compare
# thread counts set their own).
EFFLOW_NUM_THREADS=1 ctest --test-dir build --output-on-failure -j "$(nproc)" --timeout 900 "$@"
