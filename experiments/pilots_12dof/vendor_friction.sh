#!/usr/bin/env bash
# One-off check: the teacher on the project's G1 with the joint damping and friction of the vendor's own
# MuJoCo model (unitree_mujoco's g1_29dof.xml: damping 0.05 N m s/rad, frictionloss 0.2 N m on every joint;
# the project's model has none), upper body welded and held by PD: uneven, seed 41, 16 x 20 s, case I; and
# forward on flat ground held, seed 3, 8 x 20 s. The variant model lives in a temporary folder.
#   bash experiments/pilots_12dof/vendor_friction.sh      (from the repository root)
set -euo pipefail
T=checkpoints/stages/urg_teacher_g1_12dof.onnx
o=experiments/pilots_12dof
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
sed 's|<joint damping="0.0" frictionloss="0.0"/>|<joint damping="0.05" frictionloss="0.2"/>|' robots/g1_mjcf/g1_29dof.xml \
  > "$d/g1_29dof.xml"
grep -q 'frictionloss="0.2"' "$d/g1_29dof.xml"
run() {  # run NAME [options...]: the summary lines, without the temporary path
  local n=$1
  shift
  cmr-sim2sim --robot "$d/g1_29dof.xml" --policy $T "$@" 2>&1 | grep -v "^episodes:" | sed "s|$d/||g" > "$o/teacher_vendor_friction_$n.txt"
}
uneven=(--terrain uneven --difficulty 0.5 --noise-case I --episodes 16 --duration 20 --seed 41)
run welded_seed41 "${uneven[@]}"
run held_seed41 "${uneven[@]}" --perturb locked_hold_scale=1
run held_forward_seed3 --commands forward --episodes 8 --duration 20 --seed 3 --perturb locked_hold_scale=1
