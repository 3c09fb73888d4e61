#!/usr/bin/env bash
# Configures and builds efflow (Release, -march=native, benchmarks included) into build/. Extra
# arguments go to CMake's configure step, e.g. scripts/build.sh -DEFFLOW_ARCH=x86-64-v3
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DEFFLOW_BUILD_BENCHMARKS=ON "$@"
cmake --build build -j "$jobs"
