#!/usr/bin/env bash
# Pilot stages after fair12-v5, all four methods (or METHODS): fair12-v5's stage-7 options continued for 1000
# iterations on SEED (default 7) with pushes of PUSH m/s every INTERVAL s (default 0.5 and 3, stage 7's) and any
# further cmr-train options given after NAME (e.g. --hard-weight 2); RECIPE names the recipe in the infos. From
# fair12-v5 (the recipe's stage 7, checkpoints/stages/<method>_12dof_stage7.pt; these pilots ran from its copy then
# shipped, checkpoints/<method>_g1_12dof.pt), or with FROM=TAG from checkpoints/stages/<method>_12dof_TAG.pt; writes
# checkpoints/stages/<method>_12dof_NAME.{pt,onnx} and train12_<method>_NAME.log here. From the repository root:
#   PUSH=0.8 INTERVAL=2 bash experiments/pilots_12dof/stage_v6.sh p8_stage8
#   PUSH=0.8 INTERVAL=2 SEED=8 FROM=p8_stage8 bash experiments/pilots_12dof/stage_v6.sh p8_stage9
set -euo pipefail
name=$1
shift
T=checkpoints/stages/urg_teacher_g1_12dof.onnx
pushed=(--beta-zero 0 --max-difficulty 0.7 --renew-terrain 125 --perturb "push_mps=${PUSH:-0.5}"
  --perturb "push_interval_s=${INTERVAL:-3}" --terrain flat --terrain uneven --terrain uneven --terrain uneven --lr 1e-4
  --alpha-proprio 2 --noise-terms base_ang_vel)
for m in ${METHODS:-cmr him lcp naive}; do
  s=checkpoints/stages/${m}_12dof_${name}
  init=checkpoints/stages/${m}_12dof_stage7.pt
  [ -z "${FROM:-}" ] || init=checkpoints/stages/${m}_12dof_${FROM}.pt
  cmr-train --method "$m" --teacher $T --recipe "${RECIPE:-fair12-pilot}" --seed "${SEED:-7}" --gp-weight 3e-8 \
    --envs 64 --steps 8 --updates 4 --batch 512 --keep-up --iterations 1000 --init "$init" "${pushed[@]}" "$@" \
    --out "$s.pt" --resume 2> "experiments/pilots_12dof/train12_${m}_${name}.log"
  cmr-export "$s.pt" -o "$s.onnx"
done
