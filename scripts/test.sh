#!/usr/bin/env bash
# Builds efflow and runs the whole test suite (GoogleTest through CTest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
# Tests run two programs at a time on two cores, one thread each (the tests that compare
# thread counts set their own).
EFFLOW_NUM_THREADS=1 ctest --test-dir build --output-on-failure -j "$(nproc)" --timeout 900
