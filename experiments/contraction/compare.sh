#!/usr/bin/env bash
# Issue #62, item 3: what contraction bought or cost. The shipped 29-DOF CMR against the pilot that
# contracts most while its latent still tells states apart (p11: lambda 100, kappa 0.1, ratio form, 1200
# iterations; exported as contracting_g1_29dof.onnx so that cmr-report's significance table reads
# "CMR - contracting"), random commands on flat and uneven ground under noise cases I-V, 16 episodes of
# 20 s each, on seed 941 (never used for tuning), with the contraction probe; then cmr-report's tables,
# significance (2 standard errors) and the t-SNE of latents along trajectories under noise case V.
#   bash experiments/contraction/compare.sh      (after pilot.sh NAME=p11_ratio_l100_long ...)
set -euo pipefail
cd "$(dirname "$0")/../.."
D=checkpoints/stages/contraction
pilot=$D/contracting_g1_29dof.onnx
[ -f "$pilot" ] || cmr-export "$D/p11_ratio_l100_long.pt" -o "$pilot" > /dev/null
out=experiments/contraction/compare
mkdir -p "$out"
cmr-sim2sim --policy export/cmr_g1_29dof.onnx --policy "$pilot" --terrain flat --terrain uneven \
  --noise-case I --noise-case II --noise-case III --noise-case IV --noise-case V \
  --episodes 16 --duration 20 --seed 941 --workers 2 --probe --metrics-out "$out/random.json"
rm -rf "$out/report"
cmr-report "$out/random.json" -o "$out/report" --tsne-noise V
