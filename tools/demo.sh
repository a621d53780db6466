#!/usr/bin/env bash
# The README's demo: cmr-sim2sim on the project's G1 model with the project's exported CMR policy,
# on uneven terrain under noise case I (the paper's setting). Extra arguments go to cmr-sim2sim.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cmr="$root/export/cmr_g1_29dof.onnx"
teacher="$root/../shared/teachers/ppo_g1_29dof.onnx"
if [ -f "$cmr" ]; then
  exec cmr-sim2sim --policy "$cmr" --terrain uneven --noise-case I "$@"
fi
if [ -f "$teacher" ]; then
  echo "demo: no shipped CMR policy in export/; running the teacher from ../shared" >&2
  exec cmr-sim2sim --policy "$teacher" --contract "$root/examples/contracts/holosoma_ppo_g1_29dof.toml" "$@"
fi
echo "demo: export/cmr_g1_29dof.onnx and ../shared/teachers/ppo_g1_29dof.onnx are both absent;" \
  "run your own: cmr-sim2sim --policy MODEL.onnx [--contract CONTRACT.toml]" >&2
exit 1
