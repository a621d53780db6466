#!/usr/bin/env bash
# Regenerates results/paper/: the paper's comparison (CMR against HIM, LCP and naive PPO) on the
# shipped exports, in MuJoCo with random commands: every terrain under noise cases I to V, the
# contraction probe, then cmr-report's tables and figures. About 10 minutes on 2 cores.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
out=results/paper
args=()
for m in cmr him lcp naive; do args+=(--policy "export/${m}_g1_29dof.onnx"); done
for t in flat uneven slope stairs_up stairs_down stepping_stones balance_beam; do args+=(--terrain "$t"); done
for c in I II III IV V; do args+=(--noise-case "$c"); done
cmr-sim2sim "${args[@]}" --episodes 8 --duration 20 --seed 0 --workers 2 --probe --metrics-out "$out/campaign.json"
cmr-report "$out/campaign.json" -o "$out/report"
