#!/usr/bin/env bash
# A pilot's evaluation on the tuning seeds (issue #62; README's rule): its export, the impulse probe on seed 11
# (16 episodes, II-V) and the standing rule v3 on seeds 5 6 5.   NAME=p2_lam2 DOF=29 bash experiments/contraction/eval_pilot.sh
# With ACCEPT=1: the acceptance seeds instead (probe 931; rule v3 on 911 912 913).
set -euo pipefail
cd "$(dirname "$0")/../.."
NAME=${NAME:?}; DOF=${DOF:-29}
D=checkpoints/stages/contraction/$NAME
mkdir -p "$D"
onnx=$D/cmr_g1_${DOF}dof_stand.onnx
[ -f "$onnx" ] || nice -n 10 cmr-export "checkpoints/stages/contraction/$NAME.pt" -o "$onnx" > /dev/null
if [ "${ACCEPT:-0}" = 1 ]; then pseed=931; seeds=(911 912 913); tag=accept; else pseed=11; seeds=(5 6 5); tag=tuning; fi
nice -n 10 python experiments/contraction/decay.py "$onnx" --seed $pseed --episodes 16 --out "$D/decay_$tag.json"
[ "${PROBE_ONLY:-0}" = 1 ] && exit 0
nice -n 10 python experiments/standing/accept.py --rule v3 --seeds "${seeds[@]}" --out "$D/standing_$tag.json" "$onnx"
