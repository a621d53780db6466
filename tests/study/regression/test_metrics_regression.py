"""CI regression on the shipped policies' metrics, and proof that it can fail."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import onnx
import pytest

from cmr_deploy.core.contract import METADATA_KEY
from cmr_deploy.core.paths import REPO as ROOT
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.study.regression import (
    BASELINE_FILE,
    POLICIES,
    compare,
    evaluate_shipped,
    fixed_evaluation,
    load_baseline,
)

EXPORTS = [ROOT / "export" / f"{p}.onnx" for p in POLICIES]
pytestmark = pytest.mark.skipif(
    not all(p.is_file() for p in EXPORTS) or not BASELINE_FILE.is_file(), reason="no shipped exports or baseline yet"
)


@pytest.fixture(scope="module")
def baseline():
    return load_baseline()


def test_shipped_policies_match_baseline(baseline):
    checks = compare(evaluate_shipped(), baseline)
    bad = [c.line() for c in checks if not c.ok]
    assert checks and not bad, "\n".join(bad)


def _flagged(current_for_cmr, baseline):
    only = {POLICIES[0]: baseline[POLICIES[0]]}
    return [c for c in compare({POLICIES[0]: current_for_cmr}, only) if not c.ok]


def test_regression_flags_a_perturbed_weight(baseline, tmp_path):
    model = onnx.load(str(EXPORTS[0]))
    init = {t.name: t for t in model.graph.initializer}
    name = next(n for n in init if "actor" in n and n.endswith("weight"))
    w = onnx.numpy_helper.to_array(init[name]).copy()
    w *= 1.0 + 0.3 * np.random.default_rng(0).standard_normal(w.shape).astype(w.dtype)
    init[name].CopyFrom(onnx.numpy_helper.from_array(w, name))
    path = tmp_path / "perturbed.onnx"
    onnx.save(model, str(path))
    assert _flagged(fixed_evaluation(OnnxPolicy(path)), baseline)


def test_regression_flags_a_changed_pd_gain(baseline, tmp_path):
    pol = OnnxPolicy(EXPORTS[0])
    soft = dataclasses.replace(pol.contract, kp=[k * 0.5 for k in pol.contract.kp])
    model = onnx.load(str(EXPORTS[0]))
    for p in model.metadata_props:
        if p.key == METADATA_KEY:
            p.value = json.dumps(soft.to_dict())
    path = tmp_path / "soft_gains.onnx"
    onnx.save(model, str(path))
    assert _flagged(fixed_evaluation(OnnxPolicy(path)), baseline)
