#!/usr/bin/env bash
# Issue #62, item 3, the terrains compare.sh left out: the shipped 29-DOF CMR against the contracting
# pilot (p11) on slope (random commands, noise cases I-V, 16 x 20 s) and in the paper comparison's forward
# sweep (four hard terrains x five difficulties x noise cases I and IV, 8 x 20 s), seed 941; then
# cmr-report over these and compare.sh's random.json.
#   bash experiments/contraction/compare_terrains.sh      (after compare.sh)
set -euo pipefail
cd "$(dirname "$0")/../.."
pilot=checkpoints/stages/contraction/contracting_g1_29dof.onnx
out=experiments/contraction/compare
pols=(--policy export/cmr_g1_29dof.onnx --policy "$pilot")
cmr-sim2sim "${pols[@]}" --terrain slope --noise-case I --noise-case II --noise-case III --noise-case IV \
  --noise-case V --episodes 16 --duration 20 --seed 941 --workers 2 --metrics-out "$out/slope.json"
sweep=()
for t in stairs_up stairs_down stepping_stones balance_beam; do sweep+=(--terrain "$t"); done
for d in 0 0.25 0.5 0.75 1; do sweep+=(--difficulty "$d"); done
cmr-sim2sim "${pols[@]}" "${sweep[@]}" --commands forward --noise-case I --noise-case IV --episodes 8 \
  --duration 20 --seed 941 --workers 2 --metrics-out "$out/forward.json"
rm -rf "$out/report"
cmr-report "$out/random.json" "$out/slope.json" "$out/forward.json" -o "$out/report" --tsne-noise V
