"""Metric regression for the shipped policies: a short fixed evaluation compared with a committed baseline.

The evaluation: 2 episodes x 10 s, seed 0, noise case I, flat and uneven terrain. A metric passes
when |value - baseline| <= atol + rtol * |baseline| (tolerances below, per metric). On one machine
the numbers are bit-identical; the tolerances absorb what another CPU's floating point may change
in a chaotic 10 s rollout, while a changed policy weight or PD gain moves the metrics well past them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from cmr_deploy.errors import CmrError
from cmr_deploy.noise import NoiseConfig
from cmr_deploy.policy import OnnxPolicy
from cmr_deploy.sim2sim import RunConfig, evaluate

ROOT = Path(__file__).resolve().parent.parent
BASELINE_FILE = ROOT / "tests" / "regression" / "baselines.json"
POLICIES = ("cmr_g1_29dof", "naive_g1_29dof")  # the exported CMR model and one baseline
TERRAINS = ("flat", "uneven")
# metric: (rtol, atol)
TOLERANCES = {
    "tracking_error": (0.10, 0.01),
    "tracking_error_lin": (0.10, 0.01),
    "joint_power": (0.10, 1.0),
    "dof_vel": (0.15, 0.5),
    "action_rate": (0.15, 0.005),
    "distance": (0.25, 0.1),
    "fall_rate": (0.0, 0.0),
    "episode_length": (0.05, 0.0),
}


@dataclass
class Check:
    key: str
    metric: str
    value: float
    baseline: float
    ok: bool

    def line(self) -> str:
        mark = "ok  " if self.ok else "FAIL"
        return f"{mark} {self.key:<32} {self.metric:<20} {self.value:12.5g} baseline {self.baseline:12.5g}"


def fixed_evaluation(policy: OnnxPolicy) -> dict[str, dict[str, float]]:
    """{terrain: {metric: mean}} of the fixed evaluation."""
    out = {}
    for terrain in TERRAINS:
        cfg = RunConfig(
            episodes=2, duration=10.0, seed=0, terrain=terrain, difficulty=0.5, noise=NoiseConfig.from_case("I")
        )
        res = evaluate(policy, cfg)
        out[terrain] = {k: res["summary"][k]["mean"] for k in TOLERANCES}
    return out


def evaluate_shipped(export_dir: Path = ROOT / "export") -> dict[str, dict[str, dict[str, float]]]:
    """{policy: {terrain: {metric: mean}}} for the shipped exported policies."""
    out = {}
    for name in POLICIES:
        path = export_dir / f"{name}.onnx"
        if not path.is_file():
            raise CmrError(f"shipped policy missing: {path}")
        out[name] = fixed_evaluation(OnnxPolicy(path))
    return out


def compare(current: dict, baseline: dict) -> list[Check]:
    """Every (policy, terrain, metric) of the baseline checked against the current numbers."""
    checks = []
    for pol, terrains in baseline.items():
        for terrain, metrics in terrains.items():
            for metric, ref in metrics.items():
                rtol, atol = TOLERANCES[metric]
                val = current.get(pol, {}).get(terrain, {}).get(metric, float("nan"))
                ok = abs(val - ref) <= atol + rtol * abs(ref)
                checks.append(Check(f"{pol}/{terrain}", metric, val, ref, bool(ok)))
    return checks


def load_baseline(path: Path = BASELINE_FILE) -> dict:
    if not path.is_file():
        raise CmrError(f"no regression baseline at {path}; run tools/update_baselines.py")
    return json.loads(path.read_text())["metrics"]
