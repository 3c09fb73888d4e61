#!/usr/bin/env bash
# The runtime as a user gets it: this build installed into a scratch prefix, then the C example
# built against the install twice (pkg-config efflow-runtime, and CMake's
# find_package(efflow COMPONENTS runtime)) and the Python example run with the installed
# binding (which finds the installed libefflow_runtime by itself); each must print exactly the
# actions of the fixture's recording. No LD_LIBRARY_PATH: RPATHs find the libraries.
#   installed_test.sh BUILD_DIR SOURCE_DIR FIXTURE_DIR WORK_DIR
set -euo pipefail
build=$1 source=$2 fixture=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
prefix=$work/prefix
cmake --install "$build" --prefix "$prefix" > /dev/null
unset LD_LIBRARY_PATH EFFLOW_RUNTIME_LIB
example=$source/core/runtime/examples/act_from_recording.c
expected=$fixture/recording.txt.actions

pc_dir=$(dirname "$(find "$prefix" -name efflow-runtime.pc | head -n 1)")
cc -std=c99 -Wall -Werror "$example" $(PKG_CONFIG_PATH=$pc_dir pkg-config --cflags --libs efflow-runtime) \
  -o "$work/act_pkgconfig"
"$work/act_pkgconfig" "$fixture/policy.efpb" "$fixture/recording.txt" 2> /dev/null | cmp - "$expected"

cmake -S "$source/tests/runtime/installed_consumer" -B "$work/consumer" \
  -DCMAKE_PREFIX_PATH="$prefix" -DEXAMPLE_SOURCE="$example" > /dev/null
cmake --build "$work/consumer" > /dev/null
"$work/consumer/act_from_recording" "$fixture/policy.efpb" "$fixture/recording.txt" 2> /dev/null |
  cmp - "$expected"

python=$(command -v /usr/bin/python3 || command -v python3)
PYTHONPATH=$prefix/share/efflow/python "$python" "$source/core/runtime/examples/act_from_recording.py" \
  "$fixture/policy.efpb" "$fixture/recording.txt" | cmp - "$expected"
echo "runtime installed at $prefix: C (pkg-config, find_package) and Python act as recorded"
rm -rf "$work"
