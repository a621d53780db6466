#!/usr/bin/env bash
# A stage 8 candidate for fair12-v5, all four methods: fair12-v5's stage 7 continued for 1000 iterations on
# new streams (seed 7), its options unchanged (noise U(0, 2) on base_ang_vel only). Reads fair12-v5,
# checkpoints/stages/<method>_12dof_stage7.pt (it ran from its copy then shipped, checkpoints/<method>_g1_12dof.pt),
# writes checkpoints/stages/<method>_12dof_v5_stage8.{pt,onnx} and train12_<method>_v5_stage8.log here. Run from
# the repository root.
set -euo pipefail
T=checkpoints/stages/urg_teacher_g1_12dof.onnx
pushed=(--beta-zero 0 --max-difficulty 0.7 --renew-terrain 125 --perturb push_mps=0.5 --perturb push_interval_s=3
  --terrain flat --terrain uneven --terrain uneven --terrain uneven --lr 1e-4 --alpha-proprio 2 --noise-terms base_ang_vel)
for m in ${METHODS:-cmr him lcp naive}; do
  s=checkpoints/stages/${m}_12dof_v5_stage8
  cmr-train --method "$m" --teacher $T --recipe fair12-v5 --seed 7 --gp-weight 3e-8 --envs 64 --steps 8 --updates 4 \
    --batch 512 --keep-up --iterations 1000 --init "checkpoints/stages/${m}_12dof_stage7.pt" "${pushed[@]}" --out "$s.pt" --resume \
    2> "results/pilots_12dof/train12_${m}_v5_stage8.log"
  cmr-export "$s.pt" -o "$s.onnx"
done
