#!/usr/bin/env bash
# Tuning checks of the PPO pilot (ppo_student.py) and of the policy it started from (never acceptance seeds):
# uneven ground, case I, seeds 41-48 as 41-44 and 45-48 (4 x 16 x 20 s each), at difficulty 0.5 (the
# acceptance's) and 0.7 (where falls are frequent enough to tell rates apart), and flat ground, case I,
# seed 41 (16 x 20 s) for tracking. Run from anywhere:
#   bash experiments/pilots_12dof/ppo_check.sh NAME FILE.onnx
set -euo pipefail
n=$1
f=$(realpath "$2")
cd "$(dirname "$0")/../.."
o=experiments/pilots_12dof
for d in 0.5 0.7; do
  for s in 41 45; do
    cmr-sim2sim --policy "$f" --terrain uneven --difficulty $d --noise-case I --episodes 16 --duration 20 --seed $s \
      --seeds 4 --metrics-out "$o/${n}_d${d}_seeds${s}-$((s + 3)).json" > "$o/${n}_d${d}_seeds${s}-$((s + 3)).txt" 2>&1
  done
done
cmr-sim2sim --policy "$f" --terrain flat --noise-case I --episodes 16 --duration 20 --seed 41 \
  --metrics-out "$o/${n}_flat_seed41.json" > "$o/${n}_flat_seed41.txt" 2>&1
