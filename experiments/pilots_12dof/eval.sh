#!/usr/bin/env bash
# The replay pilot's check (tuning seed 41, never an acceptance seed): 16 x 20 s random commands on
# uneven ground, difficulty 0.5, noise case I, for the shipped 12-DOF CMR and the pilot, two at a time.
#   bash experiments/pilots_12dof/eval.sh NAME=FILE.onnx ...
set -euo pipefail
cd "$(dirname "$0")/../.."
for a in "$@"; do
  n=${a%%=*}; f=${a#*=}
  cmr-sim2sim --policy "$f" --terrain uneven --difficulty 0.5 --noise-case I --episodes 16 --duration 20 \
    --seed "${SEED:-41}" --metrics-out "experiments/pilots_12dof/${n}_seed${SEED:-41}.json" > "experiments/pilots_12dof/${n}_seed${SEED:-41}.txt" 2>&1 &
  while [ "$(jobs -r | wc -l)" -ge 2 ]; do sleep 2; done
done
wait
