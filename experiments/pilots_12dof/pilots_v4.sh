#!/usr/bin/env bash
# fair12-v4's CMR pilots (stage 7 candidates; stage 6 = the recipe's, `s6n`): from fair12-v4's stage 6,
# s7w (the recipe's stage 7), s7a1 (proprioceptive noise U(0, 1)), s7h (upper body held by PD in
# training); from fair12-v3's stage 6, v3h (held, no noise); s8 from fair12-v4's CMR. Writes checkpoints/stages/pilot_<name>_cmr.*
# and train12_pilot_<name>_cmr.log here (s7w and s7a1 were run with --recipe fair12-v4: s7w was fair12-v4's
# CMR stage 7). Run from the repository root; fair12-v4's stage 6 is now checkpoints/stages/cmr_12dof_v4_stage6.pt
# and its CMR (the s8 pilot's start) is in git:
#   git show 8608ebf:checkpoints/cmr_g1_12dof.pt > checkpoints/stages/cmr_g1_12dof_v4.pt
set -euo pipefail
. experiments/pilots_12dof/pilot_run.sh
run s7w checkpoints/stages/cmr_12dof_v4_stage6.pt 2
run s7a1 checkpoints/stages/cmr_12dof_v4_stage6.pt 1
run s7h checkpoints/stages/cmr_12dof_v4_stage6.pt 2 --perturb locked_hold_scale=1
run v3h checkpoints/stages/cmr_12dof_v3_stage6.pt 0 --perturb locked_hold_scale=1  # fair12_v3.sh's stage 6
# s8: from fair12-v4's CMR (stage 7), 1000 more at lr 3e-5 on seed 7 (run with --recipe fair12-v4)
cmr-train --method cmr --teacher $T --recipe fair12-v4 --seed 7 --gp-weight 3e-8 --envs 64 --steps 8 --updates 4 \
  --batch 512 --keep-up --iterations 1000 --init checkpoints/stages/cmr_g1_12dof_v4.pt --alpha-proprio 2 \
  "${common[@]/1e-4/3e-5}" --out checkpoints/stages/pilot_s8_cmr.pt --resume 2> experiments/pilots_12dof/train12_pilot_s8_cmr.log
cmr-export checkpoints/stages/pilot_s8_cmr.pt -o checkpoints/stages/pilot_s8_cmr.onnx
