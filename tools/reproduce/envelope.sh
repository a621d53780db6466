#!/usr/bin/env bash
# The reality-gap envelope (issue 28): each policy on flat ground under noise case I, 16 x 20 s of
# random commands per level, one axis varied at a time, and each policy unperturbed on the reference G1
# in ../shared (the robot model as an axis); then cmr-report's envelope figures, margins and models table,
# and tools/reproduce/compare_models.py's list of what differs between the two models. Prints its own wall time.
#
#   bash tools/reproduce/envelope.sh                 # results/envelope/*.json, results/envelope/report/
#   EPISODES=8 bash tools/reproduce/envelope.sh      # a quicker look
#
# Policies: the teacher in ../shared (Holosoma's, with its contract), the four shipped 29-DOF students,
# and, where present, unitree_rl_gym's 12-DOF LSTM teacher (exported by tools/reproduce/train_recipe_12dof.sh),
# the 12-DOF students and unitree_rl_lab's Isaac Lab policy (RL_LAB=its deploy folder, below). Seed 11 (not a seed any training or acceptance was tuned on).
set -euo pipefail
cd "$(dirname "$0")/../.."
EPISODES=${EPISODES:-16}
SEED=${SEED:-11}
WORKERS=${WORKERS:-2}
OUT=results/envelope
mkdir -p "$OUT"
REFERENCE=${REFERENCE:-../shared/reference/g1/g1.xml}  # the robot-model axis: each policy on it, unperturbed
SWEEPS=(  # levels wide enough to find each policy's edge (the first envelope ended some sweeps before it)
  --sweep action_latency_ms=20,40,60,80,100
  --sweep obs_delay_ms=20,40,60
  --sweep kp_scale=0.7,0.85,1.3,1.6
  --sweep kd_scale=0.5,2,4
  --sweep effort_scale=0.3,0.4,0.5,0.7
  --sweep foot_friction=0.2,0.3,0.5
  --sweep added_mass_kg=5,10,20
  --sweep gyro_bias_rad_s=0.1,0.2,0.4,0.6
  --sweep orientation_bias_rad=0.02,0.05,0.1
)
T0=$(date +%s)
run() {  # run <name> <cmr-sim2sim policy args...>: the sweeps on the project's G1, the base on the reference
  local name=$1
  shift
  local common=(--terrain flat --noise-case I --episodes "$EPISODES" --duration 20 --seed "$SEED" --workers "$WORKERS")
  [ -f "$OUT/$name.json" ] || cmr-sim2sim "$@" "${common[@]}" "${SWEEPS[@]}" --metrics-out "$OUT/$name.json" \
    > "$OUT/$name.txt"
  [ -f "$REFERENCE" ] && { [ -f "$OUT/${name}_reference.json" ] || cmr-sim2sim "$@" "${common[@]}" \
    --robot "$REFERENCE" --metrics-out "$OUT/${name}_reference.json" > "$OUT/${name}_reference.txt"; }
  return 0
}
if [ -f ../shared/teachers/ppo_g1_29dof.onnx ]; then
  run teacher_29 --policy ../shared/teachers/ppo_g1_29dof.onnx --contract examples/contracts/holosoma_ppo_g1_29dof.toml
fi
run students_29 --policy export/cmr_g1_29dof.onnx --policy export/him_g1_29dof.onnx \
  --policy export/lcp_g1_29dof.onnx --policy export/naive_g1_29dof.onnx
[ -f checkpoints/stages/urg_teacher_g1_12dof.onnx ] && run teacher_12 --policy checkpoints/stages/urg_teacher_g1_12dof.onnx
# a foreign-format example, where given: unitree_rl_lab's G1 velocity policy (Isaac Lab), RL_LAB = its
# deploy/robots/g1/config/policy/velocity/v0 folder (exported/policy.onnx, params/deploy.yaml: not shipped
# here), linked under a name that says what it is (the folder is git-ignored)
if [ -n "${RL_LAB:-}" ] && [ -f "$RL_LAB/exported/policy.onnx" ]; then
  mkdir -p "$OUT/foreign"
  ln -sf "$(cd "$RL_LAB" && pwd)/exported/policy.onnx" "$OUT/foreign/unitree_rl_lab_g1_29dof.onnx"
  run rl_lab_29 --policy "$OUT/foreign/unitree_rl_lab_g1_29dof.onnx" --contract "$RL_LAB/params/deploy.yaml"
fi
twelve=()
for m in cmr him lcp naive; do [ -f "export/${m}_g1_12dof.onnx" ] && twelve+=(--policy "export/${m}_g1_12dof.onnx"); done
[ ${#twelve[@]} -gt 0 ] && run students_12 "${twelve[@]}"
cmr-report "$OUT"/*.json -o "$OUT/report" --tsne-trajectories 0 > /dev/null
[ -f "$REFERENCE" ] && python tools/reproduce/compare_models.py --robot "$REFERENCE" > "$OUT/report/model_differences.md"
cat "$OUT/report/envelope.md"
echo "envelope: $(( $(date +%s) - T0 )) s"
