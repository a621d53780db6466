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
#   bash experiments/pilots_12dof/pilots_v5.sh NAME...
set -euo pipefail
. experiments/pilots_12dof/pilot_run.sh
check() {  # check NAME INIT ALPHA [options...]: run, then the tuning checks
  run "$@"
  bash experiments/pilots_12dof/check.sh "$1" "checkpoints/stages/pilot_${1}_cmr.onnx"
}
V3=checkpoints/stages/cmr_12dof_v3_stage6.pt
for n in "$@"; do
  case $n in
    v3a2) check v3a2 $V3 2 ;;
    v3a05) check v3a05 $V3 0.5 ;;
    v3imu) check v3imu $V3 2 --noise-terms base_ang_vel,projected_gravity ;;
    v3joint) check v3joint $V3 2 --noise-terms dof_pos,dof_vel ;;
    v3av) check v3av $V3 2 --noise-terms base_ang_vel ;;
    v3h3) check v3h3 $V3 0 --perturb locked_hold_scale=3 ;;
    *) echo "unknown pilot $n" >&2; exit 2 ;;
  esac
done
