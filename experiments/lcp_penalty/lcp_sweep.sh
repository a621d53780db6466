#!/usr/bin/env bash
# LCP's penalty weight on a small sweep (checkpoints/README.md): each weight trains an LCP student
# with the penalty at the student's own sampled actions (LCP's definition), on the shipped
# baselines' budget and recipe (1200 iterations x 8 environments x 24 steps = 230k samples, height-map
# noise only), exports it, and evaluates 16 episodes x 20 s of random commands, seed 100 (not the
# acceptance seeds), flat and uneven ground under noise case I. Weight 0 is naive PPO's student.
#   bash experiments/lcp_penalty/lcp_sweep.sh [WEIGHT ...]        (default 0.000001 0.00001 0.0001 0.0005 0.002)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
out=experiments/lcp_penalty/results
work=${LCP_SWEEP_WORK:-$(mktemp -d)}
mkdir -p "$out"
weights=("$@")
[ ${#weights[@]} -gt 0 ] || weights=(0.000001 0.00001 0.0001 0.0005 0.002)
for w in "${weights[@]}"; do
  ckpt="$work/lcp_w$w.pt"
  cmr-train --method lcp --gp-weight "$w" --iterations 1200 --envs 8 --workers 1 --seed 0 --out "$ckpt" \
    2> "$out/train_w$w.log" | tail -1
  cmr-export "$ckpt" -o "$work/lcp_w$w.onnx" | head -1
  cmr-sim2sim --policy "$work/lcp_w$w.onnx" --terrain flat --terrain uneven --noise-case I \
    --episodes 16 --seed 100 --workers 2 --metrics-out "$out/eval_w$w.json" > "$out/eval_w$w.txt"
  sed -i "s#$work/##g" "$out/eval_w$w.json" "$out/eval_w$w.csv" "$out/train_w$w.log"  # no paths of this machine
  cat "$out/eval_w$w.txt"
done
