#!/usr/bin/env bash
# fair12-v5 pilots (CMR only, 1000 iterations each, seed 6, the recipe's stage-6 options): can a student keep
# fair12-v3's skill on bumps (trained without proprioceptive noise) and walk with the upper body held by PD?
#   v3a2: from fair12-v3's stage 6, proprioceptive noise U(0, 2) restored
#   v3a05: the same at U(0, 0.5)
#   v3imu, v3joint: from fair12-v3's stage 6, noise U(0, 2) on the IMU's terms only (base_ang_vel,
#         projected_gravity) or on the joints' only (dof_pos, dof_vel) (--noise-terms)
#   v3av: from fair12-v3's stage 6, noise U(0, 2) on base_ang_vel only
#   v3h3: from fair12-v3's stage 6, no noise, the upper body held in training at 3x the hold gains (the teacher
#         walks there: 0 falls in 16 uneven episodes on seed 41, against 16 of 16 at 1x)
# Writes checkpoints/stages/pilot_<name>_cmr.* and train12_pilot_<name>_cmr.log here. Run from the repository root:
#   bash results/pilots_12dof/pilots_v5.sh NAME...
set -euo pipefail
T=checkpoints/stages/urg_teacher_g1_12dof.onnx
common=(--beta-zero 0 --max-difficulty 0.7 --renew-terrain 125 --perturb push_mps=0.5 --perturb push_interval_s=3
  --terrain flat --terrain uneven --terrain uneven --terrain uneven --lr 1e-4)
run() {  # run NAME INIT ALPHA [options...]
  local name=$1 init=$2 alpha=$3
  shift 3
  cmr-train --method cmr --teacher $T --recipe fair12-pilot --seed 6 --gp-weight 3e-8 --envs 64 --steps 8 \
    --updates 4 --batch 512 --keep-up --iterations 1000 --init "$init" --alpha-proprio "$alpha" "${common[@]}" "$@" \
    --out "checkpoints/stages/pilot_${name}_cmr.pt" --resume 2> "results/pilots_12dof/train12_pilot_${name}_cmr.log"
  cmr-export "checkpoints/stages/pilot_${name}_cmr.pt" -o "checkpoints/stages/pilot_${name}_cmr.onnx"
  bash results/pilots_12dof/check.sh "$name" "checkpoints/stages/pilot_${name}_cmr.onnx"
}
V3=checkpoints/stages/cmr_12dof_v3_stage6.pt
for n in "$@"; do
  case $n in
    v3a2) run v3a2 $V3 2 ;;
    v3a05) run v3a05 $V3 0.5 ;;
    v3imu) run v3imu $V3 2 --noise-terms base_ang_vel,projected_gravity ;;
    v3joint) run v3joint $V3 2 --noise-terms dof_pos,dof_vel ;;
    v3av) run v3av $V3 2 --noise-terms base_ang_vel ;;
    v3h3) run v3h3 $V3 0 --perturb locked_hold_scale=3 ;;
    *) echo "unknown pilot $n" >&2; exit 2 ;;
  esac
done
