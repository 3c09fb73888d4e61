#!/usr/bin/env bash
# Builds efflow's unit tests with AddressSanitizer + UndefinedBehaviorSanitizer (GCC) into
# build-sanitize/ and runs them under them: any memory error, leak or undefined behaviour fails
# the test that caused it. CI runs it after the Release suite (.ci/run).
#   scripts/test-sanitize.sh [CTEST_ARGS...]       e.g. -R Config  to run a part
# What runs: every test labelled unit (tests/CMakeLists.txt), which includes a replay of each fuzz
# target's seed corpus and the runtime's C API on a bundle made by the (sanitized) efflow binary.
# Release only: the process-level tests (label process: they drive the efflow binary or an
# install; here the binary runs only to make the runtime's fixture, and a Python interpreter, or
# a program built without -fsanitize, cannot load a library built with ASan unless the ASan
# runtime is preloaded) and the speed bounds (label speed: their bounds are for an optimised
# build). -O1 -g1: the sanitizers' checks with line numbers in their reports, for a fraction of
# the compile time of -O2 -g (benchmarks/results/ci.md).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
build=${SANITIZE_BUILD_DIR:-build-sanitize}
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DEFFLOW_SANITIZE=address,undefined -DEFFLOW_BUILD_BENCHMARKS=OFF
cmake --build "$build" -j "$(nproc)" --target efflow_unit_tests

# Leaks inside system libraries efflow cannot free are suppressed by name (tests/sanitize/).
export ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=0
export LSAN_OPTIONS=suppressions=$root/tests/sanitize/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:suppressions=$root/tests/sanitize/ubsan.supp
EFFLOW_NUM_THREADS=1 ctest --test-dir "$build" --output-on-failure -j "$(nproc)" --timeout 1800 \
  -L unit "$@"
