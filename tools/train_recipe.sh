#!/usr/bin/env bash
# One training recipe for the four methods (the fair comparison): the same stages, noise, terrains,
# difficulty ranges, iterations (so samples: every iteration collects --envs x --steps) and learning
# rates for cmr, him, lcp and naive; each method adds only its own loss terms.
#
#   stage 1 (the paper's setting): height-map noise alpha 1 only, flat and uneven terrain, difficulty
#           U(0, 0.6), beta (the teacher's share of the executed action) 1 -> 0 over 40 % of it;
#   stage 2 (fine-tuning from stage 1): proprioceptive noise alpha ~ U(0, 2) per episode as well,
#           difficulty U(0, 0.9), pure DAgger (beta 0).
#
#   bash tools/train_recipe.sh            # all four; METHODS="him lcp" for some
#
# Resumable: a finished stage (its checkpoint exists) is skipped, an interrupted one resumes from
# its state file. Logs go to checkpoints/train_<method>_stage<k>.log.
set -euo pipefail
cd "$(dirname "$0")/.."
RECIPE=${RECIPE:-two-stage-v1}
S1=${S1:-1500}
S2=${S2:-1500}
SEED=${SEED:-0}
METHODS=${METHODS:-"cmr him lcp naive"}
mkdir -p checkpoints/stages
for m in $METHODS; do
  one=checkpoints/stages/${m}_stage1.pt
  two=checkpoints/${m}_g1_29dof.pt
  if [ ! -f "$one" ]; then
    cmr-train --method "$m" --recipe "$RECIPE" --seed "$SEED" --iterations "$S1" --out "$one" --resume \
      2> "checkpoints/train_${m}_stage1.log"
    rm -f "$two" "${two%.pt}.state.pt"  # a new stage 1: stage 2 starts over from it
  fi
  if [ ! -f "checkpoints/stages/${m}_stage2.done" ]; then
    cmr-train --method "$m" --recipe "$RECIPE" --seed "$SEED" --init "$one" --alpha-proprio 2 --beta-zero 0 \
      --max-difficulty 0.9 --iterations "$S2" --out "$two" --resume 2> "checkpoints/train_${m}_stage2.log"
    touch "checkpoints/stages/${m}_stage2.done"
  fi
  cmr-export "$two"
done
