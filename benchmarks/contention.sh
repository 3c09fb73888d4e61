#!/usr/bin/env bash
# Training beside other work (benchmarks/results/contention.md): the wall time of the toy run
# and the train-step rate of the main job's configuration, idle, beside 1 and 2 one-thread busy
# loops and beside a compile, for each efflow binary given, at its default thread count. The
# binaries alternate inside each repeat, so that drifts of the machine hit them alike.
#   benchmarks/contention.sh [--repeats N] [--main-steps N] NAME=EFFLOW_BINARY ...
# Run it from the repository root with data/stack_d1.hdf5 collected (README's main job does).
# Prints one line per measurement (tab-separated) and a median table in Markdown.
set -euo pipefail
repeats=3
main_steps=300
binaries=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --repeats) repeats=$2; shift 2 ;;
    --main-steps) main_steps=$2; shift 2 ;;
    *=*) binaries+=("$1"); shift ;;
    *) echo "contention.sh: expected NAME=BINARY, --repeats N or --main-steps N, got '$1'" >&2; exit 2 ;;
  esac
done
[[ ${#binaries[@]} -gt 0 ]] || { echo "contention.sh: give at least one NAME=BINARY" >&2; exit 2; }
[[ -f data/stack_d1.hdf5 ]] || { echo "contention.sh: data/stack_d1.hdf5 is missing (collect it first)" >&2; exit 2; }
scratch=$(mktemp -d)
load_pids=()
stop_load() {
  for pid in "${load_pids[@]:-}"; do [[ -n "$pid" ]] && kill "$pid" 2>/dev/null || true; done
  for pid in "${load_pids[@]:-}"; do [[ -n "$pid" ]] && wait "$pid" 2>/dev/null || true; done
  load_pids=()
}
trap 'stop_load; rm -rf "$scratch"' EXIT
start_load() {  # idle | busy1 | busy2 | compile
  case "$1" in
    busy1) bash -c 'while :; do :; done' & load_pids+=($!) ;;
    busy2) for _ in 1 2; do bash -c 'while :; do :; done' & load_pids+=($!); done ;;
    compile)  # a C++ translation unit heavy in templates compiled over and over, two at a time
      for _ in 1 2; do
        bash -c "while :; do g++ -std=c++20 -O2 -I/usr/include/eigen3 -c '$scratch/load.cc' \
          -o /dev/null; done" &
        load_pids+=($!)
      done ;;
  esac
  sleep 1
}
cat > "$scratch/load.cc" <<'EOF'
#include <Eigen/Dense>
#include <map>
#include <regex>
#include <string>
Eigen::MatrixXf product(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b) { return a * b; }
Eigen::Matrix4d inverse(const Eigen::Matrix4d& m) { return m.inverse(); }
bool matches(const std::string& s) { return std::regex_match(s, std::regex("[a-z]+[0-9]*")); }
std::map<std::string, double> table() { return {{"a", 1.0}}; }
EOF

toy_seconds() {  # BINARY
  local start end
  start=$(date +%s.%N)
  "$1" train configs/experiments/toy_cfm.yaml train.steps=400 --out "$scratch/toy" > /dev/null 2>&1
  end=$(date +%s.%N)
  rm -rf "$scratch/toy"
  echo "$end - $start" | bc
}
main_rate() {  # BINARY: it/s over the run's last logging window, from metrics.jsonl
  "$1" train configs/experiments/bullet_state.yaml task=stack_d1 policy=efficientflow \
    train.steps="$main_steps" train.lr=2e-3 train.schedule_steps=60000 train.data_parallel=2 \
    train.log_every=50 eval.every=0 eval.episodes=1 'eval.nfe=[1]' eval.workers=1 \
    --out "$scratch/main" > /dev/null 2>&1
  python3 - "$scratch/main/metrics.jsonl" <<'EOF'
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1]) if '"loss"' in l]
a, b = lines[-3], lines[-1]  # the rate over the last 100 steps, start-up excluded
print(f"{(b['step'] - a['step']) / (b['elapsed_s'] - a['elapsed_s']):.3f}")
EOF
  rm -rf "$scratch/main"
}

results=$scratch/results.tsv
for load in idle busy1 busy2 compile; do
  start_load "$load"
  for ((r = 0; r < repeats; ++r)); do
    for entry in "${binaries[@]}"; do
      name=${entry%%=*} binary=${entry#*=}
      printf '%s\t%s\ttoy_s\t%s\n' "$name" "$load" "$(toy_seconds "$binary")" | tee -a "$results"
      printf '%s\t%s\tmain_it_per_s\t%s\n' "$name" "$load" "$(main_rate "$binary")" | tee -a "$results"
    done
  done
  stop_load
done
python3 - "$results" <<'EOF'
import statistics, sys
rows = [l.rstrip("\n").split("\t") for l in open(sys.argv[1])]
med = {}
for name, load, metric, value in rows:
    med.setdefault((name, metric, load), []).append(float(value))
names = list(dict.fromkeys(r[0] for r in rows))
loads = ["idle", "busy1", "busy2", "compile"]
print("\n| binary | measure | " + " | ".join(loads) + " | beside 2 loops / idle |")
print("|---|---|" + "---|" * (len(loads) + 1))
for name in names:
    for metric in ("toy_s", "main_it_per_s"):
        m = {l: statistics.median(med[(name, metric, l)]) for l in loads if (name, metric, l) in med}
        ratio = m["busy2"] / m["idle"]
        print(f"| {name} | {metric} | " + " | ".join(f"{m[l]:.2f}" for l in loads) + f" | {ratio:.2f} |")
EOF
