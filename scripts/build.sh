#!/usr/bin/env bash
# Configures and builds efflow (Release, -march=native) into build/. Extra arguments go to
# CMake's configure step, e.g. scripts/build.sh -DEFFLOW_ARCH=x86-64-v3
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release "$@"
cmake --build build -j "$jobs"
