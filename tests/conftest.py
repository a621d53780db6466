"""Shared fixtures: paths to ../shared data (skipped when absent) and tiny generated ONNX policies."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHARED = (ROOT / ".." / "shared").resolve()
FIXTURES = ROOT / "tests" / "fixtures"
TEACHER_ONNX = SHARED / "teachers" / "ppo_g1_29dof.onnx"
TEACHER_TOML = FIXTURES / "teacher_g1_29dof.toml"
REFERENCE_G1 = SHARED / "reference" / "g1" / "g1.xml"


@pytest.fixture
def teacher_onnx() -> Path:
    if not TEACHER_ONNX.is_file():
        pytest.skip("../shared/teachers/ppo_g1_29dof.onnx is absent")
    return TEACHER_ONNX


@pytest.fixture
def reference_g1() -> Path:
    if not REFERENCE_G1.is_file():
        pytest.skip("../shared/reference/g1/g1.xml is absent")
    return REFERENCE_G1


@pytest.fixture
def teacher_contract():
    from cmr_deploy.core import contract

    return contract.load_toml(TEACHER_TOML)
