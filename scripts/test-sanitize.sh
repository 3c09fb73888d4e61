#!/usr/bin/env bash
# Builds efflow with AddressSanitizer + UndefinedBehaviorSanitizer (GCC) into build-sanitize/
# and runs the test suite under them: any memory error, leak or undefined behaviour fails the
# test that caused it. CI runs it after the Release suite (.ci/run).
#   scripts/test-sanitize.sh [CTEST_ARGS...]       e.g. -R Config  to run a part
# Left out here, run in Release only: the tests that measure speed (their bounds are for an
# optimised build), the three slowest process-level tests (sweeps over Slurm and the local
# pool, the out-of-tree plugin build), which exercise no efflow code the others do not, and the
# main job at a tiny scale (MainJob.: its MP4 video, through OpenCV's FFmpeg writer, has not
# been run under the sanitizers yet), and the runtime's Python binding and install tests (a Python
# interpreter, or a program built without -fsanitize, cannot load a library built with ASan
# unless the ASan runtime is preloaded).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
build=${SANITIZE_BUILD_DIR:-build-sanitize}
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DEFFLOW_SANITIZE=address,undefined -DEFFLOW_BUILD_BENCHMARKS=OFF
cmake --build "$build" -j "$(nproc)"

release_only='runtime_python|runtime_installed|RendersManyFramesPerSecond|ManyKeysTest\.|SlurmTaskStoppedBySigterm|LocalBackendRunsResumesAndSkipsFinishedJobs|out_of_tree_plugin|MainJob\.'
# Leaks inside system libraries efflow cannot free are suppressed by name (tests/sanitize/).
export ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=0
export LSAN_OPTIONS=suppressions=$root/tests/sanitize/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:suppressions=$root/tests/sanitize/ubsan.supp
EFFLOW_NUM_THREADS=1 ctest --test-dir "$build" --output-on-failure -j "$(nproc)" --timeout 1800 \
  -E "$release_only" "$@"
