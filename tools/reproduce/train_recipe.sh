#!/usr/bin/env bash
# One training recipe for the four methods (the fair comparison), "fair-v3": the same stages, noise,
# terrains, difficulty ranges, iterations (so samples: every iteration collects --envs x --steps =
# 64 x 8 = 512, pinned here) and learning rates for cmr, him, lcp and naive; each method adds only
# its own loss terms.
#
#   stage 1 (the paper's setting): height-map noise alpha 1 only, flat and uneven terrain (half the
#           environment groups each), difficulty U(0, 0.6), beta (the teacher's share of the
#           executed action) 1 -> 0 over 40 % of it; 2600 iterations;
#   stage 2 (from stage 1): proprioceptive noise alpha ~ U(0, 2) per episode as well, difficulty
#           U(0, 0.9), pure DAgger (beta 0); 1600 iterations;
#   stage 3 (from stage 2): as stage 2 with three uneven groups for each flat one and learning rate
#           1e-4; 1000 iterations;
#   stage 4 (from stage 3, added in fair-v2): stage 3 continued for 1000 more iterations on new terrain
#           and command streams (seed + 3);
#   stage 5 (from stage 4, added in fair-v3): stage 4 continued for 1000 iterations at learning rate
#           3e-5 (the step annealed) on new streams (seed + 4). fair-v1 was stages 1-3, fair-v2 1-4.
#
#   bash tools/reproduce/train_recipe.sh            # all four; METHODS="him lcp" for some; GP_WEIGHT for LCP's
#
# Resumable: a finished stage (its checkpoint exists) is skipped, an interrupted one resumes from
# its state file. Logs go to checkpoints/train_<method>_stage<k>.log, stage checkpoints to
# checkpoints/stages/, the last stage to checkpoints/<method>_g1_29dof.pt (then exported).
set -euo pipefail
cd "$(dirname "$0")/../.."
RECIPE=${RECIPE:-fair-v3}
S1=${S1:-2600}
S2=${S2:-1600}
S3=${S3:-1000}
S4=${S4:-1000}
S5=${S5:-1000}
SEED=${SEED:-0}
GP_WEIGHT=${GP_WEIGHT:-3e-8}  # LCP's penalty weight (the other methods ignore it); fair-v1/v2: 1e-7
METHODS=${METHODS:-"cmr him lcp naive"}
PRECISION=${PRECISION:-fp32}  # the learner's arithmetic: fp32, as stages 1-4 ran before --precision existed
mkdir -p checkpoints/stages
stage() {  # stage <method> <k> <out> <iterations> [options...]
  local m=$1 k=$2 out=$3 its=$4
  shift 4
  if [ ! -f "checkpoints/stages/${m}_stage${k}.done" ]; then
    cmr-train --method "$m" --recipe "$RECIPE" --precision "$PRECISION" --seed "${STAGE_SEED:-$SEED}" \
      --gp-weight "$GP_WEIGHT" --envs 64 --steps 8 --updates 4 --batch 512 --iterations "$its" \
      --out "$out" --resume "$@" \
      2> "checkpoints/train_${m}_stage${k}.log"
    rm -f "${out%.pt}.state.pt"
    touch "checkpoints/stages/${m}_stage${k}.done"
  fi
}
for m in $METHODS; do
  s=checkpoints/stages/${m}
  stage "$m" 1 "${s}_stage1.pt" "$S1"
  stage "$m" 2 "${s}_stage2.pt" "$S2" --init "${s}_stage1.pt" --alpha-proprio 2 --beta-zero 0 --max-difficulty 0.9
  late=(--alpha-proprio 2 --beta-zero 0 --max-difficulty 0.9 --terrain flat --terrain uneven --terrain uneven
    --terrain uneven)
  stage "$m" 3 "${s}_stage3.pt" "$S3" --init "${s}_stage2.pt" "${late[@]}" --lr 1e-4
  STAGE_SEED=$((SEED + 3)) stage "$m" 4 "${s}_stage4.pt" "$S4" --init "${s}_stage3.pt" "${late[@]}" --lr 1e-4
  STAGE_SEED=$((SEED + 4)) stage "$m" 5 "checkpoints/${m}_g1_29dof.pt" "$S5" --init "${s}_stage4.pt" "${late[@]}" --lr 3e-5
  cmr-export "checkpoints/${m}_g1_29dof.pt"
done
