"""What the tests share, imported as `support` (tests/ is on the path: pytest puts conftest.py's folder
there): the paths to the repository and to ../shared's data, `need` (skip a test whose prerequisite is
missing, fail it in CI), and the modules helpers (contracts, tiny policies, CLI runs), onnx_models
(generated ONNX policies) and dds (the rehearsals' emulator, cmr-deploy runs and wire listener)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SUITE = pytest.StashKey[tuple]()  # (default tests, slow tests, their files) the run collected (conftest)
SHARED = (ROOT / ".." / "shared").resolve()
TEACHER_ONNX = SHARED / "teachers" / "ppo_g1_29dof.onnx"
TEACHER_TOML = ROOT / "examples" / "contracts" / "holosoma_ppo_g1_29dof.toml"
REFERENCE_G1 = SHARED / "reference" / "g1" / "g1.xml"
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def need(ok: bool, why: str) -> None:
    """Skip a test whose prerequisite is missing; in CI, fail it instead (CI must have everything)."""
    if not ok:
        (pytest.fail if IN_CI else pytest.skip)(why)
