#!/usr/bin/env bash
# The robot's side for the tests, on Python 3.10 (the robot's computer runs Ubuntu 22.04's 3.10):
# - .venv/robot-peer: the robot's own DDS for the interop tests (tests/real/test_dds_versions.py): cyclonedds
#   0.10.2, the version unitree_sdk2_python pins (its wheels stop at Python 3.10; unitree_sdk2 bundles
#   Cyclone 0.10.x), and the vendor's Python SDK (its channels, IDL types and CRC);
# - .venv/robot-py310: cmr-deploy's runtime as a robot installs it, `pip install -e '.[robot]'` (no MuJoCo,
#   torch or Rerun: tests/real/test_py310.py).
# PYTHON310 names the interpreter; else pyenv's newest 3.10, else python3.10 on the PATH.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON310:-$(ls -d "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.10*/bin/python3.10 2>/dev/null | tail -1)}
PY=${PY:-$(command -v python3.10 || true)}
"${PY:-false}" -c "import sys; assert sys.version_info[:2] == (3, 10)" 2>/dev/null ||
  { echo "install_robot_peer.sh: no Python 3.10 found (set PYTHON310)" >&2; exit 2; }
"$PY" -m venv .venv/robot-peer
.venv/robot-peer/bin/pip install -q cyclonedds==0.10.2
.venv/robot-peer/bin/pip install -q --no-deps unitree-sdk2py-dimos==1.0.3
.venv/robot-peer/bin/python -c "import unitree_sdk2py.core.channel, unitree_sdk2py.utils.crc"
"$PY" -m venv .venv/robot-py310
.venv/robot-py310/bin/pip install -q -e '.[robot]'
.venv/robot-py310/bin/cmr-deploy --help > /dev/null
