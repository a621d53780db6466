#!/usr/bin/env bash
# Regenerates results/paper/: the paper's comparison (CMR against HIM, LCP and naive PPO) on the
# shipped exports, in MuJoCo:
#   random.json   random commands on flat, uneven and slope ground under noise cases I to V, with the
#                 contraction probe: the tracking, power and smoothness tables;
#   forward.json  forward traverses of the four hard terrains at difficulties 0 .. 1 under noise
#                 cases I and IV: success, progress and terrain levels (the paper's locomotion
#                 distance "across all terrain types and difficulty levels");
#   teacher.json  the same sweep for the blind teacher from ../shared (when present), for reference;
# then cmr-report's tables and figures over all three (significance.md: CMR against each baseline).
#   DOF=12 bash tools/reproduce/paper_comparison.sh   the paper's 12-DOF setting: export/<method>_g1_12dof.onnx and
#                                           unitree_rl_gym's LSTM teacher, into results/paper_12dof/
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
DOF=${DOF:-29}
out=results/paper
[ "$DOF" = 12 ] && out=results/paper_12dof
mkdir -p "$out"
pols=()
for m in cmr him lcp naive; do pols+=(--policy "export/${m}_g1_${DOF}dof.onnx"); done
sweep=()
for t in stairs_up stairs_down stepping_stones balance_beam; do sweep+=(--terrain "$t"); done
for d in 0 0.25 0.5 0.75 1; do sweep+=(--difficulty "$d"); done
common=(--episodes 8 --duration 20 --seed 0 --workers 2)

# 16 episodes per setting for the random-command tables: their differences are tested at 2 standard errors
cmr-sim2sim "${pols[@]}" --terrain flat --terrain uneven --terrain slope \
  --noise-case I --noise-case II --noise-case III --noise-case IV --noise-case V \
  --episodes 16 --duration 20 --seed 0 --workers 2 --probe --metrics-out "$out/random.json"
start=$(date +%s)
cmr-sim2sim "${pols[@]}" "${sweep[@]}" --commands forward --noise-case I --noise-case IV \
  "${common[@]}" --metrics-out "$out/forward.json"
echo "forward sweep (4 exports x 4 terrains x 5 difficulties x 2 noise cases x 8 episodes): $(( $(date +%s) - start )) s" >&2
files=("$out/random.json" "$out/forward.json")
teacher=../shared/teachers/ppo_g1_29dof.onnx
teacher_contract=(--contract examples/contracts/holosoma_ppo_g1_29dof.toml)
if [ "$DOF" = 12 ]; then teacher=checkpoints/stages/urg_teacher_g1_12dof.onnx; teacher_contract=(); fi
if [ -f "$teacher" ]; then
  cmr-sim2sim --policy "$teacher" "${teacher_contract[@]}" "${sweep[@]}" \
    --commands forward --noise-case I --noise-case IV "${common[@]}" --metrics-out "$out/teacher.json"
  files+=("$out/teacher.json")
fi
rm -rf "$out/report"
cmr-report "${files[@]}" -o "$out/report"
