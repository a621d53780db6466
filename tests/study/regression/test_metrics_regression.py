"""CI regression on the shipped policies' metrics, its provenance (the simulator it was measured on, the
exports' sha256), its tests' arithmetic, and (slow) proof per export that a degraded policy is caught."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import onnx
import pytest

from cmr_deploy.core.contract import METADATA_KEY
from cmr_deploy.core.fileio import sha256_file
from cmr_deploy.core.paths import REPO as ROOT
from cmr_deploy.evaluate.provenance import PINNED, versions
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.study.regression import (
    POLICIES,
    against_baseline,
    falls_that_flag,
    fisher_worse,
    fixed_evaluation,
    load_baseline,
)


@pytest.fixture(scope="module")
def baseline():
    return load_baseline()


def test_the_baseline_is_of_the_installed_simulator_and_the_shipped_exports(baseline):
    have = versions()
    for lib in PINNED:
        assert baseline["versions"][lib] == have[lib], (
            f"the baseline was measured with {lib} {baseline['versions'][lib]}, {have[lib]} is installed: check the "
            "new version as docs/simulator.md says, then regenerate (tools/maintain/update_baselines.py)"
        )
    assert set(baseline["metrics"]) == set(POLICIES)
    for name in POLICIES:
        assert sha256_file(ROOT / "export" / f"{name}.onnx") == baseline["policies_sha256"][name], (
            f"export/{name}.onnx changed since the baseline: regenerate it (tools/maintain/update_baselines.py)"
        )


# the default suite checks the 29-DOF CMR export (20 s); the slow run, after it, the other seven
MATCH = [pytest.param(n, marks=() if n == "cmr_g1_29dof" else pytest.mark.slow) for n in POLICIES]


@pytest.mark.parametrize("name", MATCH)
def test_shipped_policy_matches_baseline(baseline, name):
    current = {name: fixed_evaluation(OnnxPolicy(ROOT / "export" / f"{name}.onnx"))}
    checks = against_baseline(current, {name: baseline["metrics"][name]})
    bad = [c.line() for c in checks if not c.ok]
    assert len(checks) == 14 and not bad, "\n".join(bad)


def test_the_fall_test_against_a_hand_computation():
    # 3 of 4 against 0 of 4: P(X >= 3), X ~ hypergeometric(8 episodes, 3 falls, 4 drawn) = C(3,3) C(5,1) / C(8,4)
    assert fisher_worse(3, 4, 0, 4) == pytest.approx(5 / 70)
    assert fisher_worse(0, 32, 0, 32) == 1.0
    assert falls_that_flag(32, 0, 32) == 7  # as the module docstring states
    assert fisher_worse(7, 32, 0, 32) < 0.01 <= fisher_worse(6, 32, 0, 32)
    # a policy that truly falls in 30 % of 32 episodes: caught (>= 7 falls) 89 % of the time
    caught = sum(math.comb(32, k) * 0.3**k * 0.7 ** (32 - k) for k in range(7, 33))
    assert caught == pytest.approx(0.89, abs=0.01)


def test_a_shift_beyond_z_standard_errors_is_flagged(baseline):
    name = POLICIES[0]
    ref = baseline["metrics"][name]
    worse = json.loads(json.dumps(ref))
    s = ref["uneven"]["tracking_error_lin"]
    worse["uneven"]["tracking_error_lin"]["mean"] += 4.5 * math.sqrt(2 * s["std"] ** 2 / ref["uneven"]["n"])
    worse["flat"]["falls"] = 7
    bad = {(c.key, c.metric) for c in against_baseline({name: worse}, {name: ref}) if not c.ok}
    assert bad == {(f"{name}/uneven", "tracking_error_lin"), (f"{name}/flat", "falls")}


def scaled_actions(src, dst, factor: float):
    """The export with its action output multiplied by `factor` (a weaker policy, same contract)."""
    model = onnx.load(str(src))
    out = OnnxPolicy(src).contract.action_output
    for node in model.graph.node:
        node.output[:] = [f"{out}_raw" if o == out else o for o in node.output]
    model.graph.initializer.append(onnx.numpy_helper.from_array(np.array(factor, np.float32), "degrade_factor"))
    model.graph.node.append(onnx.helper.make_node("Mul", [f"{out}_raw", "degrade_factor"], [out]))
    onnx.save(model, str(dst))
    return dst


@pytest.mark.slow
@pytest.mark.parametrize("name", POLICIES)
def test_a_degraded_export_is_caught(baseline, tmp_path, name):
    """Every shipped export with its actions scaled by 0.7: flagged against its own baseline."""
    path = scaled_actions(ROOT / "export" / f"{name}.onnx", tmp_path / "degraded.onnx", 0.7)
    checks = against_baseline({name: fixed_evaluation(OnnxPolicy(path))}, {name: baseline["metrics"][name]})
    assert any(not c.ok for c in checks), "\n".join(c.line() for c in checks)


@pytest.mark.slow
def test_regression_flags_a_changed_pd_gain(baseline, tmp_path):
    src = ROOT / "export" / f"{POLICIES[0]}.onnx"
    pol = OnnxPolicy(src)
    soft = dataclasses.replace(pol.contract, kp=[k * 0.5 for k in pol.contract.kp])
    model = onnx.load(str(src))
    for p in model.metadata_props:
        if p.key == METADATA_KEY:
            p.value = json.dumps(soft.to_dict())
    path = tmp_path / "soft_gains.onnx"
    onnx.save(model, str(path))
    name = POLICIES[0]
    checks = against_baseline({name: fixed_evaluation(OnnxPolicy(path))}, {name: baseline["metrics"][name]})
    assert any(not c.ok for c in checks)
