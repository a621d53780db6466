#!/usr/bin/env bash
# Tuning checks of one 12-DOF export (never acceptance seeds): uneven ground, seeds 41-44, 4 x 16 x 20 s,
# difficulty 0.5, case I, with the upper body welded and held by PD (--perturb locked_hold_scale=1); and
# 8 x 20 s forward at 0.5 m/s on flat ground held, seed 3 (WELDED=1: the first only). Run from anywhere:
#   bash experiments/pilots_12dof/check.sh NAME FILE.onnx
set -euo pipefail
n=$1
f=$(realpath "$2")
cd "$(dirname "$0")/../.."
o=experiments/pilots_12dof
uneven=(--terrain uneven --difficulty 0.5 --noise-case I --episodes 16 --duration 20 --seed 41 --seeds 4)
cmr-sim2sim --policy "$f" "${uneven[@]}" --metrics-out "$o/${n}_seeds41-44.json" > "$o/${n}_seeds41-44.txt" 2>&1
[ -z "${WELDED:-}" ] || exit 0
cmr-sim2sim --policy "$f" "${uneven[@]}" --perturb locked_hold_scale=1 --metrics-out "$o/${n}_held_seeds41-44.json" \
  > "$o/${n}_held_seeds41-44.txt" 2>&1
cmr-sim2sim --policy "$f" --commands forward --episodes 8 --duration 20 --seed 3 --perturb locked_hold_scale=1 \
  --metrics-out "$o/${n}_held_forward_seed3.json" > "$o/${n}_held_forward_seed3.txt" 2>&1
