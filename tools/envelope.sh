#!/usr/bin/env bash
# The reality-gap envelope (issue 28): each policy on flat ground under noise case I, 16 x 20 s of
# random commands per level, one axis varied at a time; then cmr-report's envelope figures and margins.
#
#   bash tools/envelope.sh                 # results/envelope/*.json, results/envelope/report/
#   EPISODES=8 bash tools/envelope.sh      # a quicker look
#
# Policies: the teacher in ../shared (Holosoma's, with its contract), the four shipped 29-DOF students,
# and, where present, unitree_rl_gym's 12-DOF LSTM teacher (exported by tools/train_recipe_12dof.sh)
# and the 12-DOF students. Seed 11 (not a seed any training or acceptance was tuned on).
set -euo pipefail
cd "$(dirname "$0")/.."
EPISODES=${EPISODES:-16}
SEED=${SEED:-11}
WORKERS=${WORKERS:-2}
OUT=results/envelope
mkdir -p "$OUT"
SWEEPS=(
  --sweep action_latency_ms=20,40,60,80,100
  --sweep obs_delay_ms=20,40,60
  --sweep kp_scale=0.5,0.7,0.85,1.3
  --sweep kd_scale=0.5,2
  --sweep effort_scale=0.5,0.7,0.85
  --sweep foot_friction=0.3,0.5
  --sweep added_mass_kg=5,10,20
  --sweep gyro_bias_rad_s=0.1,0.2,0.4
  --sweep orientation_bias_rad=0.05,0.1,0.2
)
run() {  # run <name> <cmr-sim2sim policy args...>
  local name=$1
  shift
  [ -f "$OUT/$name.json" ] && return 0
  cmr-sim2sim "$@" --terrain flat --noise-case I --episodes "$EPISODES" --duration 20 --seed "$SEED" \
    --workers "$WORKERS" "${SWEEPS[@]}" --metrics-out "$OUT/$name.json" > "$OUT/$name.txt"
}
if [ -f ../shared/teachers/ppo_g1_29dof.onnx ]; then
  run teacher_29 --policy ../shared/teachers/ppo_g1_29dof.onnx --contract tests/fixtures/teacher_g1_29dof.toml
fi
run students_29 --policy export/cmr_g1_29dof.onnx --policy export/him_g1_29dof.onnx \
  --policy export/lcp_g1_29dof.onnx --policy export/naive_g1_29dof.onnx
[ -f checkpoints/stages/urg_teacher_g1_12dof.onnx ] && run teacher_12 --policy checkpoints/stages/urg_teacher_g1_12dof.onnx
twelve=()
for m in cmr him lcp naive; do [ -f "export/${m}_g1_12dof.onnx" ] && twelve+=(--policy "export/${m}_g1_12dof.onnx"); done
[ ${#twelve[@]} -gt 0 ] && run students_12 "${twelve[@]}"
cmr-report "$OUT"/*.json -o "$OUT/report" --tsne-trajectories 0 > /dev/null
cat "$OUT/report/envelope.md"
