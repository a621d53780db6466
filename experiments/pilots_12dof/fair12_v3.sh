#!/usr/bin/env bash
# fair12-v3 (tried, not shipped): fair12-v2's five stages (bash tools/reproduce/train_recipe_12dof.sh) + stage 6
# (2000 iterations) and stage 7 (1000, new streams) for all four methods, stage by stage: every group a
# new terrain patch every 125 iterations, difficulty U(0, 0.7), pushes of 0.5 m/s every 3 s, no
# proprioceptive noise, lr 1e-4. Reads checkpoints/stages/<method>_12dof_stage5.pt (a copy of fair12-v2's
# checkpoints/<method>_g1_12dof.pt), writes checkpoints/stages/<method>_12dof_stage{6,7}.{pt,onnx}
# (git-ignored; its stage 6 is fair12-v5's, copied as <method>_12dof_v3_stage6.* too); logs
# train12_<method>_stage{6,7}.log here. Run from the repository root.
set -euo pipefail
T=checkpoints/stages/urg_teacher_g1_12dof.onnx
pushed=(--alpha-proprio 0 --beta-zero 0 --max-difficulty 0.7 --renew-terrain 125 --perturb push_mps=0.5
  --perturb push_interval_s=3 --terrain flat --terrain uneven --terrain uneven --terrain uneven --lr 1e-4)
for k in 6 7; do
  for m in ${METHODS:-cmr him lcp naive}; do
    s=checkpoints/stages/${m}_12dof
    its=$([ "$k" = 6 ] && echo 2000 || echo 1000)
    cmr-train --method "$m" --teacher "$T" --recipe fair12-v3 --seed $((k - 1)) --gp-weight 3e-8 --envs 64 \
      --steps 8 --updates 4 --batch 512 --keep-up --iterations "$its" --init "${s}_stage$((k - 1)).pt" \
      "${pushed[@]}" --out "${s}_stage$k.pt" 2> "experiments/pilots_12dof/train12_${m}_stage$k.log"
    cmr-export "${s}_stage$k.pt" -o "${s}_stage$k.onnx"
  done
done
