#!/usr/bin/env bash
# Tuning check over four terrain seeds (41-44; never acceptance seeds): 4 x 16 x 20 s random commands on
# uneven ground, difficulty 0.5, noise case I, one policy per process, two at a time.
#   bash experiments/pilots_12dof/eval4.sh NAME=FILE.onnx ...
set -euo pipefail
cd "$(dirname "$0")/../.."
for a in "$@"; do
  n=${a%%=*}; f=${a#*=}
  cmr-sim2sim --policy "$f" --terrain uneven --difficulty 0.5 --noise-case I --episodes 16 --duration 20 \
    --seed 41 --seeds 4 --metrics-out "experiments/pilots_12dof/${n}_seeds41-44.json" > "experiments/pilots_12dof/${n}_seeds41-44.txt" 2>&1 &
  while [ "$(jobs -r | wc -l)" -ge 2 ]; do sleep 2; done
done
wait
