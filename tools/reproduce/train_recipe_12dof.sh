#!/usr/bin/env bash
# The 12-DOF students (the paper's main setting: the 12 leg joints driven, the upper body locked), one
# recipe and one budget for cmr, him, lcp and naive, "fair12-v8": DAgger from unitree_rl_gym's G1 LSTM
# policy (../shared/teachers/urg_g1_12dof_lstm.pt, exported here with its own deploy config as the
# contract; its LSTM state carried per environment and zeroed with each episode), the student on the
# paper's observation (cmr_observation of the teacher's contract: command, angular velocity, gravity,
# 12 joint positions and velocities, the 15 x 15 height map, the last 12-DOF action, the teacher's gait
# clock, a 6-frame proprioceptive history), the 17 upper-body joints locked at 0 rad as in the
# teacher's model.
#
#   stage 1 (the paper's setting): height-map noise alpha 1 only, flat and uneven terrain, difficulty
#           U(0, 0.6), beta 1 -> 0 over 40 % of it; S1 iterations;
#   stage 2 (from stage 1): proprioceptive noise alpha ~ U(0, 2) per episode as well, difficulty
#           U(0, 0.9), pure DAgger (beta 0); S2 iterations;
#   stage 3 (from stage 2, added in fair12-v2, as fair-v3's stage 3 for 29 DOF): three uneven groups
#           for each flat one, learning rate 1e-4; S3 iterations;
#   stage 4 (from stage 3): stage 3 continued on new terrain and command streams (seed + 3); S4;
#   stage 5 (from stage 4): stage 4 at learning rate 3e-5 (the step annealed) on new streams (seed + 4); S5;
#   stage 6 (from stage 5, fair12-v3's): every group a new terrain patch every 125 iterations,
#           difficulty U(0, 0.7), pushes of 0.5 m/s every 3 s, no proprioceptive noise, learning
#           rate 1e-4, seed + 5; S6 iterations;
#   stage 7 (from stage 6, added in fair12-v5): stage 6 on new streams (seed + 6) with noise
#           alpha ~ U(0, 2) on the angular velocity only (--noise-terms base_ang_vel: what lets a
#           student walk with its upper body held by PD, as on the robot); S7;
#   stages 8-9 (from stage 7, added in fair12-v6): stage 7 with pushes of 0.8 m/s every 2 s (seed + 7,
#           seed + 8; pilots on tuning seeds: 6 uneven falls of 256 after stage 8 against 20 with stage 7's
#           pushes); S8, S9;
#   stage 10 (from stage 9, added in fair12-v7): stage 9 on new streams (seed + 10, the pilot's) with all 4
#           minibatches of every iteration (KEEP_UP=--no-keep-up; 4 gradient steps per 512 samples
#           collected, where --keep-up's learner had managed 1 in nearly every iteration of stages 1-9;
#           pilots on tuning seeds 41-48: 12 uneven falls of 512 against stage 9's 23); S10;
#   stage 11 (from stage 10, added in fair12-v8): three runs of stage 10's options, each on its own
#           streams: two with the teacher taking over for 1 s where the student parts from it (--takeover
#           0.6; seed + 14, seed + 15) and one with 8 minibatches per iteration (seed + 12; not for naive,
#           whose run had not finished when the shipped soup was made); S11 each. The student is the
#           soup of stage 10 and its stage-11 runs (cmr-soup: every weight the mean of theirs), because
#           two runs of one stage differ by seed as much as any option did (pilots on tuning seeds 41-48:
#           8 uneven falls of 512 against stage 10's 12; twelve fresh seeds, 131-154: 7 of 768
#           against 22).
# fair12-v1 was stages 1-2, fair12-v2 stages 1-5, fair12-v3 stages 1-7 without any noise in stage 7
# (experiments/pilots_12dof/fair12_v3.sh), fair12-v4 stages 6-7 with the noise on all proprioceptive terms
# (experiments/pilots_12dof/README.md), fair12-v5 stages 1-7, fair12-v6 stages 1-9, fair12-v7 stages 1-10
# (LAST=10). Every iteration collects 64 x 8 = 512 samples, so each method gets (S1 + ... + S10 + 3 x S11)
# x 512 samples (naive 2 x S11). Stages run stage by stage across the methods (all
# four finish stage k before any starts k + 1), so a session that runs out of time leaves the four at the
# same budget. In stages 1-9 the learner keeps pace with the rollout worker (--keep-up: on these 2-core AVX2
# machines the fp32 learner is otherwise the bottleneck, 0.135 of raw physics; it is timing-dependent, each
# iteration's updates are in the checkpoint's history); stage 10 takes its 4 updates every iteration.
#
#   bash tools/reproduce/train_recipe_12dof.sh        # METHODS="cmr him" for some; LAST=5 to stop after stage 5
#
# Resumable: a finished stage (its .done marker) is skipped, an interrupted one resumes from its state
# file. Logs: checkpoints/train12_<method>_stage<k>.log; stages in checkpoints/stages/; the soup (LAST=10:
# stage 10) to checkpoints/<method>_g1_12dof.pt, exported to export/<method>_g1_12dof.onnx.
set -euo pipefail
cd "$(dirname "$0")/../.."
RECIPE=${RECIPE:-fair12-v8}
S1=${S1:-2000}
S2=${S2:-1000}
S3=${S3:-1000}
S4=${S4:-1000}
S5=${S5:-1000}
S6=${S6:-2000}
S7=${S7:-1000}
S8=${S8:-1000}
S9=${S9:-1000}
S10=${S10:-1000}
S11=${S11:-1000}  # each of stage 11's runs
LAST=${LAST:-11}  # the last stage to run
SEED=${SEED:-0}
GP_WEIGHT=${GP_WEIGHT:-3e-8}  # as fair-v3
METHODS=${METHODS:-"cmr him lcp naive"}
SHARED=${SHARED:-../shared/teachers}
TEACHER=checkpoints/stages/urg_teacher_g1_12dof.onnx  # the teacher's export: shared data, never committed
mkdir -p checkpoints/stages
[ -f "$TEACHER" ] || cmr-export "$SHARED/urg_g1_12dof_lstm.pt" --contract "$SHARED/unitree_rl_gym_g1.yaml" -o "$TEACHER"
stage() {  # stage <method> <k> <out> <iterations> [options...]
  local m=$1 k=$2 out=$3 its=$4
  shift 4
  if [ ! -f "checkpoints/stages/${m}_12dof_stage${k}.done" ]; then
    cmr-train --method "$m" --teacher "$TEACHER" --recipe "$RECIPE" --seed "${STAGE_SEED:-$SEED}" --gp-weight "$GP_WEIGHT" \
      --envs 64 --steps 8 --updates "${UPDATES:-4}" --batch 512 "${KEEP_UP:---keep-up}" --iterations "$its" --out "$out" --resume "$@" \
      2> "checkpoints/train12_${m}_stage${k}.log"
    rm -f "${out%.pt}.state.pt"
    touch "checkpoints/stages/${m}_12dof_stage${k}.done"
  fi
}
late=(--alpha-proprio 2 --beta-zero 0 --max-difficulty 0.9 --terrain flat --terrain uneven --terrain uneven
  --terrain uneven)
# stages 6-7: every group a new terrain patch every 125 iterations, difficulty U(0, 0.7) (at 0.9 the teacher
# itself falls 30 of 64 times), pushes of 0.5 m/s every 3 s, lr 1e-4
renewed=(--beta-zero 0 --max-difficulty 0.7 --renew-terrain 125 --terrain flat --terrain uneven --terrain uneven
  --terrain uneven --lr 1e-4)
pushed=("${renewed[@]}" --perturb push_mps=0.5 --perturb push_interval_s=3)
for m in $METHODS; do stage "$m" 1 "checkpoints/stages/${m}_12dof_stage1.pt" "$S1"; done
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  stage "$m" 2 "${s}_stage2.pt" "$S2" --init "${s}_stage1.pt" --alpha-proprio 2 --beta-zero 0 --max-difficulty 0.9
done
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  stage "$m" 3 "${s}_stage3.pt" "$S3" --init "${s}_stage2.pt" "${late[@]}" --lr 1e-4
done
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  STAGE_SEED=$((SEED + 3)) stage "$m" 4 "${s}_stage4.pt" "$S4" --init "${s}_stage3.pt" "${late[@]}" --lr 1e-4
done
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  STAGE_SEED=$((SEED + 4)) stage "$m" 5 "${s}_stage5.pt" "$S5" --init "${s}_stage4.pt" "${late[@]}" --lr 3e-5
done
[ "$LAST" -ge 6 ] || exit 0
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  STAGE_SEED=$((SEED + 5)) stage "$m" 6 "${s}_stage6.pt" "$S6" --init "${s}_stage5.pt" "${pushed[@]}" --alpha-proprio 0
done
[ "$LAST" -ge 7 ] || exit 0
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  STAGE_SEED=$((SEED + 6)) stage "$m" 7 "${s}_stage7.pt" "$S7" --init "${s}_stage6.pt" "${pushed[@]}" \
    --alpha-proprio 2 --noise-terms base_ang_vel
done
# stages 8-9: stage 7 with pushes of 0.8 m/s every 2 s (the teacher: 0 falls of 16 on uneven ground under them,
# 5 of 16 at 1.0 m/s)
harder=("${renewed[@]}" --perturb push_mps=0.8 --perturb push_interval_s=2 --alpha-proprio 2 --noise-terms base_ang_vel)
[ "$LAST" -ge 8 ] || exit 0
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  STAGE_SEED=$((SEED + 7)) stage "$m" 8 "${s}_stage8.pt" "$S8" --init "${s}_stage7.pt" "${harder[@]}"
done
[ "$LAST" -ge 9 ] || exit 0
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  STAGE_SEED=$((SEED + 8)) stage "$m" 9 "${s}_stage9.pt" "$S9" --init "${s}_stage8.pt" "${harder[@]}"
done
[ "$LAST" -ge 10 ] || exit 0
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  KEEP_UP=--no-keep-up STAGE_SEED=$((SEED + 10)) stage "$m" 10 "${s}_stage10.pt" "$S10" --init "${s}_stage9.pt" \
    "${harder[@]}"
done
if [ "$LAST" -lt 11 ]; then  # fair12-v7: stage 10 is the student
  for m in $METHODS; do
    cp "checkpoints/stages/${m}_12dof_stage10.pt" "checkpoints/${m}_g1_12dof.pt"
    cmr-export "checkpoints/${m}_g1_12dof.pt" -o "export/${m}_g1_12dof.onnx"
  done
  exit 0
fi
# stage 11: three runs from stage 10, each on its own streams: two with the teacher's takeover (seed + 14,
# seed + 15) and, but for naive, one with 8 minibatches per iteration (seed + 12); then the student is the
# soup of stage 10 and those runs (cmr-soup: the mean of their weights)
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  KEEP_UP=--no-keep-up STAGE_SEED=$((SEED + 14)) stage "$m" 11a "${s}_stage11a.pt" "$S11" --init "${s}_stage10.pt" \
    "${harder[@]}" --takeover 0.6
  KEEP_UP=--no-keep-up STAGE_SEED=$((SEED + 15)) stage "$m" 11b "${s}_stage11b.pt" "$S11" --init "${s}_stage10.pt" \
    "${harder[@]}" --takeover 0.6
  [ "$m" = naive ] || KEEP_UP=--no-keep-up UPDATES=8 STAGE_SEED=$((SEED + 12)) stage "$m" 11c "${s}_stage11c.pt" \
    "$S11" --init "${s}_stage10.pt" "${harder[@]}"
done
for m in $METHODS; do
  s=checkpoints/stages/${m}_12dof
  members=("${s}_stage10.pt" "${s}_stage11a.pt" "${s}_stage11b.pt")
  [ "$m" = naive ] || members+=("${s}_stage11c.pt")
  cmr-soup "${members[@]}" -o "checkpoints/${m}_g1_12dof.pt" --recipe "$RECIPE"
  cmr-export "checkpoints/${m}_g1_12dof.pt" -o "export/${m}_g1_12dof.onnx"
done
