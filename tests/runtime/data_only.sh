#!/usr/bin/env bash
# A data-only experiment end to end, as README's "Datasets efflow does not simulate": a dataset
# of a foreign task (write_foreign_dataset: keys no efflow task declares), trained with no task:
# block and its symmetry declared in data.symmetry, evaluated offline (validation loss and
# action errors on mask/valid in metrics.jsonl), refused by efflow eval (no simulator) with
# exit 2, exported, and acting from Python in a loop of the user's own, twice alike.
#   data_only.sh EFFLOW WRITER PYTHON3 SOURCE_DIR OUT_DIR
set -euo pipefail
efflow=$1 writer=$2 python=$3 source=$4 out=$5
rm -rf "$out" && mkdir -p "$out"
cd "$out"
"$writer" foreign.hdf5
"$efflow" train "$source/configs/experiments/data_only.yaml" policy=nonequi_cpu \
  data.path=foreign.hdf5 'data.obs_keys=[eef_pos, eef_quat, gripper, object]' \
  'data.symmetry={eef_pos: position, eef_quat: quaternion, gripper: invariant, object: not_equivariant}' \
  train.steps=4 train.warmup_steps=1 train.log_every=2 train.checkpoint_every=0 \
  train.diagnose_every=2 eval.every=2 --out run > train.out 2>&1
grep -q '"validation"' run/metrics.jsonl
grep -q '"diagnostics"' run/metrics.jsonl
if grep -q '"eval"' run/metrics.jsonl; then echo "data_only.sh: rollouts ran" >&2; exit 1; fi
# An equivariant encoder cannot type a not_equivariant key: refused before training, at the key.
if "$efflow" train "$source/configs/experiments/data_only.yaml" data.path=foreign.hdf5 \
  'data.obs_keys=[eef_pos, object]' 'data.symmetry={eef_pos: position, object: not_equivariant}' \
  train.steps=2 --out refused > refused.out 2>&1; then
  echo "data_only.sh: an equivariant policy on a not_equivariant key trained" >&2; exit 1
fi
grep -q "object" refused.out && [[ ! -e refused ]]
set +e
"$efflow" eval run > eval.out 2>&1
rc=$?
set -e
[[ $rc == 2 ]] && grep -q "data-only run" eval.out
"$efflow" export run --out policy.efpb > export.out
PYTHONPATH="$source/core/runtime" "$python" "$source/core/runtime/examples/act_in_own_loop.py" \
  policy.efpb 24 > actions1.txt
PYTHONPATH="$source/core/runtime" "$python" "$source/core/runtime/examples/act_in_own_loop.py" \
  policy.efpb 24 > actions2.txt
[[ $(wc -l < actions1.txt) == 24 ]] && cmp actions1.txt actions2.txt
