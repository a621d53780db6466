#!/usr/bin/env bash
# A contraction pilot (issue #62): the shipped CMR fine-tuned by DAgger with the Lipschitz term on carried
# pairs (cmr-train's default --contraction-pairs carried), every other option the student's last stage's
# (stand-v1: tools/reproduce/train_stand.sh's late29/late12, a share of zero commands so it keeps standing).
#   NAME=p1 LAM=0.05 KAPPA=0.1 ITERS=400 SEED=62 DOF=29 [FORM=ratio] bash experiments/contraction/pilot.sh
# Resumable (--resume); outputs checkpoints/stages/contraction/$NAME.pt (git-ignored) and its log.
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=${NAME:?}; LAM=${LAM:-0.05}; KAPPA=${KAPPA:-0.1}; ITERS=${ITERS:-400}; SEED=${SEED:-62}; DOF=${DOF:-29}
FORM=${FORM:-hinge}
SHARE=${STAND_SHARE:-0.3}; LR=${LR:-1e-4}; INIT=${INIT:-checkpoints/cmr_g1_${DOF}dof.pt}
OUT=checkpoints/stages/contraction
mkdir -p "$OUT"
late29=(--alpha-proprio 2 --beta-zero 0 --max-difficulty 0.9 --terrain flat --terrain uneven --terrain uneven
  --terrain uneven --envs 64 --steps 8 --updates 4 --batch 512 --precision fp32)
TEACHER12=checkpoints/stages/urg_teacher_g1_12dof.onnx
late12=(--teacher "$TEACHER12" --beta-zero 0 --max-difficulty 0.7 --renew-terrain 125 --terrain flat --terrain uneven
  --terrain uneven --terrain uneven --perturb push_mps=0.8 --perturb push_interval_s=2 --alpha-proprio 2
  --noise-terms base_ang_vel --envs 64 --steps 8 --updates 4 --batch 512 --no-keep-up)
if [ "$DOF" = 12 ]; then
  [ -f "$TEACHER12" ] || cmr-export ../shared/teachers/urg_g1_12dof_lstm.pt \
    --contract ../shared/teachers/unitree_rl_gym_g1.yaml -o "$TEACHER12"
  opts=("${late12[@]}")
else
  opts=("${late29[@]}")
fi
nice -n 10 cmr-train --method cmr --recipe contraction-pilot --seed "$SEED" --iterations "$ITERS" --lr "$LR" \
  --stand-share "$SHARE" --lam "$LAM" --kappa "$KAPPA" --contraction-form "$FORM" --init "$INIT" --out "$OUT/$NAME.pt" --resume "${opts[@]}" \
  2> "$OUT/$NAME.log"
