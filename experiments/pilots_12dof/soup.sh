#!/usr/bin/env bash
# A soup (cmr-soup: the students' weights averaged) of 12-DOF runs that continue one checkpoint, for
# all four methods (or METHODS): NAME and the tags of checkpoints/stages/<method>_12dof_TAG.pt averaged;
# writes checkpoints/stages/<method>_12dof_NAME.{pt,onnx}. From the repository root, e.g. fair12-v7 and
# its stage-11 runs:
#   bash experiments/pilots_12dof/soup.sh soup5 u4_stage10 u8_stage11 to6_stage11 to6b_stage11 c16_stage11
set -euo pipefail
name=$1
shift
for m in ${METHODS:-cmr him lcp naive}; do
  s=checkpoints/stages/${m}_12dof_${name}
  cmr-soup $(for t in "$@"; do echo "checkpoints/stages/${m}_12dof_$t.pt"; done) -o "$s.pt"
  cmr-export "$s.pt" -o "$s.onnx"
done
