"""The G1 variants' models (robots/g1_mjcf/g1_23dof.xml, g1_29dof_lock_waist.xml): what
tools/maintain/write_variants.py writes from the project's G1, each the 29-DOF model without the variant's
absent and locked joints (welded at 0 rad: every body where the 29-DOF model puts it at 0, the same mass),
usable by cmr-sim2sim --robot by name; a contract that drives a missing joint is refused in one line."""

from __future__ import annotations

import importlib.util
import json

import mujoco
import numpy as np
import pytest
from support import ROOT
from support.helpers import assert_refused, invoke

from cmr_deploy.cli.sim2sim import main as sim2sim
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.core.g1_variants import VARIANTS
from cmr_deploy.core.robot_file import ROBOTS_DIR

MODELS = {"g1_23dof": 4, "g1_29dof_lock_waist": 6}


def _tool():
    spec = importlib.util.spec_from_file_location("write_variants", ROOT / "tools" / "maintain" / "write_variants.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", MODELS)
def test_the_shipped_model_is_what_the_tool_writes(name):
    assert (ROBOTS_DIR / f"{name}.xml").read_text() == _tool().variant_xml(MODELS[name])


@pytest.mark.parametrize("name", MODELS)
def test_the_variants_joints_are_gone_and_the_rest_is_the_29_dof_robot(name):
    full = mujoco.MjModel.from_xml_path(str(ROBOTS_DIR / "g1_29dof.xml"))
    var = mujoco.MjModel.from_xml_path(str(ROBOTS_DIR / f"{name}.xml"))
    gone = set(VARIANTS[MODELS[name]].unusable())
    hinges = {var.joint(j).name for j in range(1, var.njnt)}
    assert hinges == set(G1_MOTORS) - gone and var.nu == len(hinges)
    assert var.body_mass.sum() == pytest.approx(full.body_mass.sum(), rel=1e-12)
    a, b = mujoco.MjData(full), mujoco.MjData(var)  # every joint at 0 rad, the base where the file puts it
    mujoco.mj_kinematics(full, a)
    mujoco.mj_kinematics(var, b)
    for body in range(full.nbody):
        nm = full.body(body).name
        np.testing.assert_allclose(b.body(nm).xpos, a.body(nm).xpos, atol=1e-9, err_msg=nm)
        np.testing.assert_allclose(np.abs(b.body(nm).xquat @ a.body(nm).xquat), 1.0, atol=1e-9, err_msg=nm)


def test_cmr_sim2sim_runs_a_legs_policy_on_the_23_dof_model_by_name(tmp_path):
    out = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", ROOT / "export" / "cmr_g1_12dof.onnx", "--robot", "g1_23dof", "--episodes", 1,
                         "--duration", 2, "--metrics-out", out])
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text())["provenance"]["robot"]["file"] == "robots/g1_mjcf/g1_23dof.xml"


def test_a_policy_driving_a_missing_joint_is_refused(tmp_path):
    out = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", ROOT / "export" / "cmr_g1_29dof.onnx", "--robot", "g1_29dof_lock_waist",
                         "--episodes", 1, "--duration", 2, "--metrics-out", out])
    assert_refused(r, "g1_29dof_lock_waist.xml: no joint 'waist_roll_joint'")
    assert not out.exists()
