#!/usr/bin/env bash
# Issue 29's pilot (not a shipped checkpoint): a 12-DOF CMR student with a 25-frame history (0.5 s)
# instead of 6, from scratch, on less budget than the shipped one: stage 1 of fair12 (1500 iterations)
# and stage 3's uneven-heavy setting (1000 iterations), 1,280,000 samples. Checkpoints stay in
# checkpoints/stages/ (git-ignored); logs here.
set -euo pipefail
cd "$(dirname "$0")/../.."
T=checkpoints/stages/urg_teacher_g1_12dof.onnx
S=checkpoints/stages/pilot_cmr_h25
common=(--method cmr --teacher "$T" --recipe pilot-h25 --seed 0 --gp-weight 3e-8 --envs 64 --steps 8 --updates 4
  --batch 512 --keep-up --history 25)
cmr-train "${common[@]}" --iterations 1500 --out "${S}_a.pt" 2> experiments/history_pilot/stage_a.log
cmr-train "${common[@]}" --iterations 1000 --out "${S}_b.pt" --init "${S}_a.pt" --alpha-proprio 2 --beta-zero 0 \
  --max-difficulty 0.9 --terrain flat --terrain uneven --terrain uneven --terrain uneven --lr 1e-4 \
  2> experiments/history_pilot/stage_b.log
cmr-export "${S}_b.pt" -o "${S}_b.onnx"
