#!/usr/bin/env bash
# The "stand" stage (issue #53): each shipped student fine-tuned by DAgger from its shipped checkpoint with a
# share of zero commands (--stand-share: each 4 s command draw is (0, 0, 0) with that probability), so that
# it meets standing at rest, stopping from a walk and starting from rest, each labelled by its teacher
# (both teachers stand still at a zero command). Every other option is the student's last recipe stage's:
#   29 DOF (fair-v3 stage 5): proprioceptive noise alpha ~ U(0, 2), difficulty U(0, 0.9), flat and three
#          uneven groups, pure DAgger;
#   12 DOF (fair12-v8 stage 10): terrain renewed every 125 iterations, difficulty U(0, 0.7), pushes of
#          0.8 m/s every 2 s, noise alpha ~ U(0, 2) on the angular velocity, all minibatches.
# Learning rate 1e-4, STAND_ITERS iterations (800), seed 21 (no earlier stage used it): stand-v1. stand-v2
# (RECIPE=stand-v2 INIT=checkpoints/stand OUT=checkpoints/stand2 STAND_SHARE=0.1 LR=3e-5 STAND_ITERS=600
# SEED=22): stand-v1 continued with fewer zero commands at a lower step, to win back the walking it cost.
# stand-v3 (RECIPE=stand-v3 INIT=checkpoints/stand OUT=checkpoints/stand3 STAND_SHARE=0.2 LR=3e-5
# STAND_ITERS=1200 SEED=23 STUDENTS="cmr_g1_12dof him_g1_12dof naive_g1_12dof naive_g1_29dof lcp_g1_29dof"):
# stand-v1 continued longer at a lower step with a share between the two, for the students stand-v1 left
# beyond rule v3 (experiments/standing/README.md). stand-v4 (RECIPE=stand-v4 INIT=checkpoints/stand3
# OUT=checkpoints/stand4 STAND_SHARE=0.15 LR=3e-5 STAND_ITERS=1200 SEED=24 STUDENTS=...): stand-v3 continued
# for those stand-v3 leaves beyond it. stand-v5 (RECIPE=stand-v5 INIT=checkpoints/stand OUT=checkpoints/stand5
# STAND_SHARE=0.2 LR=1e-5 STAND_ITERS=1200 SEED=25 STUDENTS="naive_g1_29dof lcp_g1_29dof"): stand-v1 continued at
# a further annealed step. stand-v6 (RECIPE=stand-v6 INIT=checkpoints OUT=checkpoints/stand6 STAND_SHARE=0.3
# LR=5e-5 STAND_ITERS=1600 SEED=26 STUDENTS=...): from the shipped students, stand-v1's change in smaller steps.
#
#   bash tools/reproduce/train_stand.sh     # all eight; STUDENTS="cmr_g1_29dof him_g1_12dof" for some
#
# Resumable: a finished student (its .done) is skipped, an interrupted one resumes from its state file. Logs:
# checkpoints/train_<recipe>_<student>.log; outputs $OUT/<student>.pt, judged by experiments/standing/accept.py.
set -euo pipefail
cd "$(dirname "$0")/../.."
RECIPE=${RECIPE:-stand-v1}
ITERS=${STAND_ITERS:-800}
SHARE=${STAND_SHARE:-0.3}
SEED=${SEED:-21}
LR=${LR:-1e-4}
INIT=${INIT:-checkpoints}  # the folder of the checkpoints it starts from
OUT=${OUT:-checkpoints/stand}
STUDENTS=${STUDENTS:-"cmr_g1_29dof him_g1_29dof lcp_g1_29dof naive_g1_29dof cmr_g1_12dof him_g1_12dof lcp_g1_12dof naive_g1_12dof"}
SHARED=${SHARED:-../shared/teachers}
TEACHER12=checkpoints/stages/urg_teacher_g1_12dof.onnx  # the 12-DOF teacher's export: shared data, never committed
mkdir -p "$OUT" checkpoints/stages
late29=(--alpha-proprio 2 --beta-zero 0 --max-difficulty 0.9 --terrain flat --terrain uneven --terrain uneven
  --terrain uneven --envs 64 --steps 8 --updates 4 --batch 512 --precision fp32)
late12=(--beta-zero 0 --max-difficulty 0.7 --renew-terrain 125 --terrain flat --terrain uneven --terrain uneven
  --terrain uneven --perturb push_mps=0.8 --perturb push_interval_s=2 --alpha-proprio 2 --noise-terms base_ang_vel
  --envs 64 --steps 8 --updates 4 --batch 512 --no-keep-up --gp-weight 3e-8)
for s in $STUDENTS; do
  out=$OUT/$s.pt
  [ -f "$OUT/$s.done" ] && continue
  m=${s%%_*}
  if [[ $s == *12dof ]]; then
    [ -f "$TEACHER12" ] || cmr-export "$SHARED/urg_g1_12dof_lstm.pt" --contract "$SHARED/unitree_rl_gym_g1.yaml" -o "$TEACHER12"
    opts=(--teacher "$TEACHER12" "${late12[@]}")
  else
    opts=(--gp-weight 3e-8 "${late29[@]}")
  fi
  cmr-train --method "$m" --recipe "$RECIPE" --seed "$SEED" --iterations "$ITERS" --lr "$LR" --stand-share "$SHARE" \
    --init "$INIT/$s.pt" --out "$out" --resume "${opts[@]}" 2> "checkpoints/train_${RECIPE}_$s.log"
  rm -f "${out%.pt}.state.pt"
  touch "$OUT/$s.done"
done
