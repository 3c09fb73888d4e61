#!/usr/bin/env bash
# Installs every Debian package efflow needs to build, test and benchmark (slurm-wlm and munge:
# the one-node cluster of scripts/local-slurm.sh that the Slurm sweep tests run on; python3 and
# numpy: the runtime's Python binding and its test; ccache: rebuilds from its cache; chromium:
# the headless browser that renders `efflow report`'s report.html in its test; clang-14 with its
# sanitizer runtimes: the sanitizer suite's compiler, scripts/test-sanitize.sh).
# One list, used by README.md and .ci/run alike. Pass --with-peers to also install
# python3-torch and python3-h5py (only for benchmarks and regenerating test fixtures).
set -euo pipefail

build_packages=(
  build-essential cmake ninja-build pkg-config git ccache
  libeigen3-dev libopencv-dev libbullet-dev libbullet-extras-dev libceres-dev
  libyaml-cpp-dev libhdf5-dev libcli11-dev nlohmann-json3-dev libplplot-dev plplot-driver-cairo
  libgtest-dev libgmock-dev libbenchmark-dev
  slurm-wlm slurm-client munge
  python3 python3-numpy
  chromium
  clang-14 libclang-rt-14-dev
)
peer_packages=(python3-torch python3-h5py python3-numpy)

packages=("${build_packages[@]}")
if [[ "${1:-}" == "--with-peers" ]]; then packages+=("${peer_packages[@]}"); fi

sudo_cmd=()
if [[ "$(id -u)" != 0 ]]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${packages[@]}"
