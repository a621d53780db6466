#!/usr/bin/env bash
# The README's demo: cmr-sim2sim on the project's G1 model with a walking policy.
# Until the project ships its own exported CMR policy, it runs the teacher from ../shared.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
teacher="$root/../shared/teachers/ppo_g1_29dof.onnx"
if [ -f "$teacher" ]; then
  exec cmr-sim2sim --policy "$teacher" --contract "$root/tests/fixtures/teacher_g1_29dof.toml" "$@"
fi
echo "demo: ../shared/teachers/ppo_g1_29dof.onnx is absent and no shipped policy exists yet;" \
  "run your own: cmr-sim2sim --policy MODEL.onnx [--contract CONTRACT.toml]" >&2
exit 1
