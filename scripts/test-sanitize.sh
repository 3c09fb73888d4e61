#!/usr/bin/env bash
# Builds efflow's unit tests with AddressSanitizer + UndefinedBehaviorSanitizer (clang) into
# build-sanitize/ and runs them under them: any memory error, leak or undefined behaviour fails
# the test that caused it. CI runs it after the Release suite (.ci/run).
#   scripts/test-sanitize.sh [CTEST_ARGS...]       e.g. -R Config  to run a part
# What runs: every test labelled unit (tests/CMakeLists.txt), which includes a replay of each fuzz
# target's seed corpus and the runtime's C API on a bundle made by an efflow binary (below).
# Release only: the process-level tests (label process: they drive the efflow binary or an
# install; a Python interpreter, or a program built without -fsanitize, cannot load a library
# built with ASan unless the ASan runtime is preloaded) and the speed bounds (label speed: their
# bounds are for an optimised build). -O1 -g1: the sanitizers' checks with line numbers in their
# reports, for a fraction of the compile time of -O2 -g (benchmarks/results/ci.md).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
build=${SANITIZE_BUILD_DIR:-build-sanitize}
# The runtime tests' fixture (a small run and its bundle) is made by the Release tree's efflow
# when there is one (CI built it just before; brought up to date here), so this tree does not
# compile the application only for that. Without a Release tree this tree builds its own.
fixture_efflow=
if [[ -f build/CMakeCache.txt ]]; then
  cmake --build build -j "$(nproc)" --target efflow
  fixture_efflow=$root/build/apps/efflow
fi
# clang 14 (Debian's, with its sanitizer runtimes; scripts/install-deps.sh): it builds this tree
# in about half of GCC's time and its instrumented tests run faster (benchmarks/results/ci.md).
# SANITIZE_CC / SANITIZE_CXX choose another compiler.
cc=${SANITIZE_CC:-clang-14} cxx=${SANITIZE_CXX:-clang++-14}
cmake -S . -B "$build" -G Ninja -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DEFFLOW_SANITIZE=address,undefined -DEFFLOW_BUILD_BENCHMARKS=OFF \
  -DEFFLOW_FIXTURE_EFFLOW="$fixture_efflow"
cmake --build "$build" -j "$(nproc)" --target efflow_unit_tests

# Leaks inside system libraries efflow cannot free are suppressed by name (tests/sanitize/).
export ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=0
export LSAN_OPTIONS=suppressions=$root/tests/sanitize/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:suppressions=$root/tests/sanitize/ubsan.supp
EFFLOW_NUM_THREADS=1 ctest --test-dir "$build" --output-on-failure -j "$(nproc)" --timeout 1800 \
  -L unit "$@"
